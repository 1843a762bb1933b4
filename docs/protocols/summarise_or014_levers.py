"""The table of run_or014_levers.sh: per configuration and member count, window accuracy on cwru-p2-test.csv for
each ensemble seed with its mean and spread (max - min), the windows right on the diagnosable (Smith and Randall Y1/Y2)
inner and outer race records (every IR and OR record but OR014 198-200: 210 windows), record 197's windows right and
the first member's inner CV error.
Usage: python3 summarise_or014_levers.py OUT_DIR "whole band light light-band" "0 1 2 3 4"
"""
import json
import os
import re
import sys

NOT_Y12 = re.compile(r"_(198|199|200)\.mat$")


def y12_and_197(report):
    right = total = r197 = 0
    for f in report["files"]:
        if f["label"] not in ("outer_race", "inner_race") or NOT_Y12.search(f["file"]):
            continue
        right += f["correct_windows"]
        total += f["windows"]
        if f["file"].endswith("_197.mat"):
            r197 = f["correct_windows"]
    return right, total, r197


out, configs, seeds = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
print("| configuration | members | accuracy per seed (%) | mean | spread | Y1/Y2 windows right per seed (of 210) "
      "| record 197 (of 10) | inner CV error (member 1) |")
print("|---|---|---|---|---|---|---|---|")
for c in configs:
    for m in (1, 3):
        acc, y12, r197, cv = [], [], [], []
        for k in seeds:
            report = json.load(open(os.path.join(out, f"{c}-eval-k{k}-m{m}.json")))
            acc.append(100 * report["overall"]["accuracy"])
            right, _total, r = y12_and_197(report)
            y12.append(right)
            r197.append(r)
            train = json.load(open(os.path.join(out, f"{c}-train-k{k}-m{m}.json")))
            cv.append(train.get("member_errors", [train["cross_validation"]["mean_error"]])[0])
        print(f"| {c} | {m} | {' / '.join(f'{a:.1f}' for a in acc)} | {sum(acc) / len(acc):.1f} | "
              f"{max(acc) - min(acc):.1f} | {' / '.join(map(str, y12))} | {' / '.join(map(str, r197))} | "
              f"{' / '.join(f'{e:.3f}' for e in cv)} |")
