"""How often each case of the verdict's rule happens (docs/results.md, "The healthy baseline and the verdict"), per
window of every row of a manifest, from `spall diagnose --json` with the row's channel, rate and speed: windows
outside the baseline with a confident fault label, labelled healthy and judged abnormal, with an unconfident fault
label and judged abnormal, inside the baseline (by label), and the records whose windows were judged healthy. The
fault rows only: `spall diagnose` reads a whole file, and the healthy row is a part of one (its false alarms are
`spall evaluate`'s). Run from docs/protocols/. Usage: python3 verdict_cases.py MANIFEST MODEL [WINDOW_S]"""
import collections
import csv
import json
import os
import re
import subprocess
import sys

S = os.environ.get("SPALL", "../../target/release/spall")
manifest, model = sys.argv[1], sys.argv[2]
window = ["--window-s", sys.argv[3]] if len(sys.argv) > 3 else []
cases = collections.Counter()
missed = collections.Counter()
for r in csv.DictReader(open(manifest)):
    if r["label"] == "healthy":
        continue
    args = [S, "diagnose", r["file"], "--model", model, "--channel", r["channel"], "--rpm", r["rpm"],
            "--sample-rate-hz", r["sample_rate_hz"], "--json"] + window
    d = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)[0]["diagnosis"]
    record = re.sub(r"^12k_Drive_End_|\.mat$", "", r["file"].rsplit("/", 1)[-1])
    for w in d["windows"]:
        truth = r["label"] if r["label"] == "ball" else "fault"
        outside = w["baseline"]["abnormal"]
        if not outside:
            cases[(truth, "inside the baseline", w["label"])] += 1
        elif w["verdict"] == "abnormal":
            cases[(truth, "abnormal", "labelled healthy" if w["label"] == "healthy" else "unconfident fault label")] += 1
        else:
            cases[(truth, "outside, verdict kept", w["label"])] += 1
        if w["verdict"] == "healthy":
            missed[record] += 1
for key, n in sorted(cases.items()):
    print(f"{' / '.join(key)}: {n}")
print("fault windows judged healthy, per record:", dict(missed) or "none")
