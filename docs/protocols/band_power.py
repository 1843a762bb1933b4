"""Cross-check (numpy/scipy, not the product): where the vibration's power lies, as the share of each band of the
Welch spectrum (1024-sample segments), averaged per simulated group and label of a set, and for the real CWRU
drive-end records named (12 kHz; the healthy record at 48 kHz is low-passed at 6 kHz and decimated by 4 as spall
does). docs/results.md, "Record 197 (OR014): the levers measured".
Usage, from docs/protocols/: python3 band_power.py SIMULATED_SET_DIR... [--real]"""
import collections
import csv
import sys

import numpy as np
import scipy.io
import scipy.signal

BANDS_HZ = [(0, 1000), (1000, 2000), (2000, 3000), (3000, 4000), (4000, 5500), (5500, 6000)]
REAL = [("normal_0_97.mat", "X097_DE_time"), ("12k_Drive_End_OR007@6_0_130.mat", "X130_DE_time"),
        ("12k_Drive_End_OR014@6_0_197.mat", "X197_DE_time"), ("12k_Drive_End_OR021@6_0_234.mat", "X234_DE_time"),
        ("12k_Drive_End_IR007_0_105.mat", "X105_DE_time"), ("12k_Drive_End_IR021_0_209.mat", "X209_DE_time")]


def shares(x, fs):
    f, p = scipy.signal.welch(x, fs, nperseg=1024 * int(fs // 12000))
    p = p[f < 6000]
    f = f[f < 6000]
    return [p[(f >= lo) & (f < hi)].sum() / p.sum() for lo, hi in BANDS_HZ]


def row(name, values):
    print(f"| {name} | " + " | ".join(f"{100 * v:.0f}" for v in values) + " |")


print("| record or simulated group and label | " + " | ".join(f"{lo}-{hi} Hz (%)" for lo, hi in BANDS_HZ) + " |")
print("|---|" + "---|" * len(BANDS_HZ))
for d in [a for a in sys.argv[1:] if a != "--real"]:
    per = collections.defaultdict(list)
    for r in csv.DictReader(open(d + "/manifest.csv")):
        per[(r["group"], r["label"])].append(shares(np.load(d + "/" + r["file"]).astype(float), float(r["sample_rate_hz"])))
    for (group, label), v in sorted(per.items()):
        row(f"{d.rstrip('/').rsplit('/', 1)[-1]} {group} {label}", np.mean(v, axis=0))
if "--real" in sys.argv:
    from cwru_manifest import CWRU_DIR
    for name, channel in REAL:
        x = scipy.io.loadmat(f"{CWRU_DIR}/{name}")[channel].ravel().astype(float)
        if name.startswith("normal"):
            spectrum = np.fft.rfft(x)
            spectrum[len(x) * 6000 // 48000:] = 0
            x = np.fft.irfft(spectrum, len(x))[::4]
        row(name.replace("12k_Drive_End_", "").replace(".mat", ""), shares(x, 12000))
