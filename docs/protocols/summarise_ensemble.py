"""The table of run_ensemble.sh: per member count, window accuracy on cwru-p2-test.csv for each ensemble seed, their
mean and spread (max - min), OR014's windows, the inner CV error of the first member and the wall time of `spall train`.
Usage: python3 summarise_ensemble.py OUT_DIR "1 3 5" "0 1 2 3 4"
"""
import json
import os
import sys

out, counts, seeds = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
print("| members | accuracy per seed (%) | mean | spread | OR014 windows | inner CV error (member 1) | train wall s |")
print("|---|---|---|---|---|---|---|")
for m in counts:
    acc, or014, cv, wall = [], [], [], []
    for k in seeds:
        report = json.load(open(os.path.join(out, f"eval-k{k}-m{m}.json")))
        acc.append(100 * report["overall"]["accuracy"])
        key = report["overall"]["per_key"].get("OR014", {"correct": 0, "total": 0})
        or014.append(f'{key["correct"]}/{key["total"]}')
        train = json.load(open(os.path.join(out, f"train-k{k}-m{m}.json")))
        cv.append(train["cross_validation"]["mean_error"])
        wall.append(float(open(os.path.join(out, f"time-k{k}-m{m}")).read().split()[-1]))
    mean = sum(acc) / len(acc)
    print(f"| {m} | {' / '.join(f'{a:.1f}' for a in acc)} | {mean:.1f} | {max(acc) - min(acc):.1f} | "
          f"{', '.join(or014)} | {' / '.join(f'{c:.3f}' for c in cv)} | {sum(wall) / len(wall):.1f} |")
