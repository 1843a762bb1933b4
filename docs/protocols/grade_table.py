"""Per Smith and Randall grade (MSSP 64-65, 2015, as issue 10 quotes them: OR014@6 records 197-200 Y2/P2/P1/N1,
every other inner and outer race record of cwru-p2-test.csv Y1/Y2, the ball records not quoted): a model's window
labels and verdicts on each group of records, from `spall diagnose --json` of every row with its channel, rate and
speed (docs/results.md, "The healthy baseline and the verdict"). Run from docs/protocols/.
Usage: python3 grade_table.py MANIFEST MODEL"""
import csv
import json
import os
import re
import subprocess
import sys

S = os.environ.get("SPALL", "../../target/release/spall")
OR014 = {"197": "Y2", "198": "P2", "199": "P1", "200": "N1"}


def group_of(row):
    number = re.search(r"_(\d+)\.mat$", row["file"]).group(1)
    if number in OR014:
        return f"OR014@6 {number}", OR014[number]
    if row["label"] == "ball":
        return "B007, B014, B021 (ball)", "not quoted"
    if row["label"] in ("inner_race", "outer_race"):
        return "IR007, IR014, IR021, OR007@6, OR021@6", "Y1/Y2"
    return None, None


manifest, model = sys.argv[1], sys.argv[2]
table = {}
for r in csv.DictReader(open(manifest)):
    name, grade = group_of(r)
    if name is None:
        continue
    out = subprocess.run([S, "diagnose", r["file"], "--model", model, "--channel", r["channel"], "--rpm", r["rpm"],
                          "--sample-rate-hz", r["sample_rate_hz"], "--json"], capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)[0]["diagnosis"]
    t = table.setdefault(name, {"grade": grade, "windows": 0, "label": 0, "class": 0, "abnormal": 0, "healthy": 0,
                                "deviation": []})
    for w in d["windows"]:
        t["windows"] += 1
        t["label"] += w["label"] == r["label"]
        t["class"] += w["verdict"] == r["label"]
        t["abnormal"] += w["verdict"] == "abnormal"
        t["healthy"] += w["verdict"] == "healthy"
    t["deviation"].append(d["baseline"]["deviation"])
print("| records | grade | windows | label right | verdict right class | verdict abnormal | verdict healthy "
      "| record deviation |")
print("|---|---|---|---|---|---|---|---|")
for name, t in table.items():
    dev = f"{min(t['deviation']):.1f}-{max(t['deviation']):.1f}" if len(t["deviation"]) > 1 else f"{t['deviation'][0]:.1f}"
    label = "(no ball class)" if t["grade"] == "not quoted" else t["label"]
    right = "-" if t["grade"] == "not quoted" else t["class"]
    print(f"| {name} | {t['grade']} | {t['windows']} | {label} | {right} | {t['abnormal']} | {t['healthy']} | {dev} |")
