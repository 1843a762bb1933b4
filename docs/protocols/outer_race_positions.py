"""Cross-check (numpy/scipy, not the product) of the simulated envelope at each outer race position: for every record
of a `spall dataset --spec outer-race-positions.toml` set, the whole-band envelope spectrum's BPFO harmonics 1-3 and
the first shaft-order sidebands of BPFO (BPFO -+ 1x), each as ln(peak within 1.5 % of the order / median of 1 order
either side), the housing RMS, and the mean per group (sensor direction) and position.
Usage, from docs/protocols/: python3 outer_race_positions.py SET_DIR
"""
import collections
import csv
import sys

import numpy as np
import scipy.signal

BPFO = 3.5848  # 6205-cwru-de, shaft orders


def strength(a, step, order):
    lo, hi, nb = int(np.floor(order * 0.985 / step)), int(np.ceil(order * 1.015 / step)), int(round(1 / step))
    background = np.median(np.r_[a[max(1, lo - nb):lo], a[hi + 1:hi + 1 + nb]])
    return float(np.log(a[lo:hi + 1].max() / background))


def lines(x, fs, rpm):
    x = x - x.mean()
    e = np.abs(scipy.signal.hilbert(x))
    a = np.abs(np.fft.rfft(e - e.mean()))
    step = fs / len(x) / (rpm / 60)
    harmonics = [strength(a, step, h * BPFO) for h in (1, 2, 3)]
    sidebands = max(strength(a, step, BPFO - 1), strength(a, step, BPFO + 1))
    return harmonics + [sidebands, float(np.sqrt(np.mean(x**2)))]


set_dir = sys.argv[1]
rows = list(csv.DictReader(open(f"{set_dir}/manifest.csv")))
by = collections.defaultdict(list)
for r in rows:
    x = np.load(f"{set_dir}/{r['file']}").astype(float)
    by[(r["group"], round(float(r["outer_race_position_deg"])))].append(
        lines(x, float(r["sample_rate_hz"]), float(r["rpm"])))
print("| sensor | position (deg) | BPFO x1 | x2 | x3 | BPFO -+ 1x sideband | RMS (m/s^2) |")
print("|---|---|---|---|---|---|---|")
for (group, position), values in sorted(by.items()):
    m = np.mean(values, axis=0)
    print(f"| {group} | {position} | {m[0]:.2f} | {m[1]:.2f} | {m[2]:.2f} | {m[3]:.2f} | {m[4]:.3g} |")
