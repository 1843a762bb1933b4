"""The shaft speed estimator on every CWRU drive-end record: `spall speed --json` per record (whole record and its
1 s windows) against the speed the file states (`X<no>RPM`, also in MANIFEST.csv). Prints a Markdown table and the
summary that docs/results.md quotes.

Usage, from the repository root:
    python3 docs/protocols/speed_cwru.py [--spall target/release/spall] [--range-rpm 1552:1983] [--mains-hz 50,60]
The data set is $SPALL_CWRU_DIR (default ../shared/data/cwru, beside the repository).

The default range is the shipped model's training range (1724.96-1802.31 rpm, `spall model inspect
models/default.spall`) widened by 10 % each way, the prior diagnosis would use; the files' speeds are not used to
search, only to score."""
import argparse
import csv
import json
import os
import statistics
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.environ.get("SPALL_CWRU_DIR", os.path.join(REPO, "..", "shared", "data", "cwru"))


def run(spall, row, range_rpm, mains_hz):
    cmd = [spall, "speed", os.path.join(DATA, row["file"]), "--channel", row["channel"],
           "--sample-rate-hz", row["sample_rate_hz"], "--range-rpm", range_rpm, "--window-s", "1", "--json"]
    if mains_hz:
        cmd += ["--mains-hz", mains_hz]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)}\n{out.stderr}")
    return json.loads(out.stdout)


def pct(part, whole):
    return f"{part}/{whole} ({100.0 * part / whole:.1f} %)"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spall", default=os.path.join(REPO, "target", "release", "spall"))
    ap.add_argument("--range-rpm", default="1552:1983")
    ap.add_argument("--mains-hz", default="")
    args = ap.parse_args()
    rows = list(csv.DictReader(open(os.path.join(DATA, "MANIFEST.csv"))))
    print("| file | load hp | file rpm | estimate rpm | error rpm | error % | confidence | 1 s windows within "
          "0.5 % / 1 % | windows confident | worst window error % | drift % |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    records, windows = [], []
    for row in rows:
        r = run(args.spall, row, args.range_rpm, args.mains_hz)
        truth = float(row["rpm"])
        err = (r["rpm"] - truth) / truth * 100.0
        records.append((err, r["confident"]))
        ws = [((w["rpm"] - truth) / truth * 100.0, w["confident"]) for w in r["drift"]["windows"]]
        windows += ws
        within = lambda lim: sum(abs(e) < lim for e, _ in ws)
        worst = max((e for e, _ in ws), key=abs)
        drift = r["drift"]["drift_fraction"]
        print(f"| {row['file']} | {row['load_hp']} | {truth:.0f} | {r['rpm']:.2f} | {r['rpm'] - truth:+.2f} | "
              f"{err:+.3f} | {r['confidence']:.2f}{'' if r['confident'] else ' (not confident)'} | "
              f"{within(0.5)}/{len(ws)} / {within(1.0)}/{len(ws)} | {sum(c for _, c in ws)}/{len(ws)} | "
              f"{worst:+.2f} | {'-' if drift is None else f'{100 * drift:.3f}'} |")
    print()
    n, m = len(records), len(windows)
    print(f"Whole records: within 0.5 %: {pct(sum(abs(e) < 0.5 for e, _ in records), n)}; within 1 %: "
          f"{pct(sum(abs(e) < 1.0 for e, _ in records), n)}; confident: {pct(sum(c for _, c in records), n)}; "
          f"median |error| {statistics.median(abs(e) for e, _ in records):.3f} %, "
          f"largest {max(abs(e) for e, _ in records):.3f} %.")
    print(f"1 s windows: within 0.5 %: {pct(sum(abs(e) < 0.5 for e, _ in windows), m)}; within 1 %: "
          f"{pct(sum(abs(e) < 1.0 for e, _ in windows), m)}; median |error| "
          f"{statistics.median(abs(e) for e, _ in windows):.3f} %.")
    conf = [e for e, c in windows if c]
    print(f"Confident 1 s windows: {pct(len(conf), m)}; of them within 0.5 %: "
          f"{pct(sum(abs(e) < 0.5 for e in conf), len(conf))}, within 1 %: {pct(sum(abs(e) < 1.0 for e in conf), len(conf))}.")


if __name__ == "__main__":
    main()
