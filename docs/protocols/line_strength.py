"""Cross-check (numpy/scipy, not the product): how strongly each fault record shows its line in the whole-band
envelope, as ln(peak within 3 % of the order / median of 1 order either side), on the first 1 s of each record.
Prints the mean per simulated group and label (by clearance bin of 2.5 um with --by-clearance) and per real bearing,
and for each real bearing the RMS of the healthy record over the RMS of its fault records (the mixing-ratio span).
Usage, from docs/protocols/: python3 line_strength.py SIMULATED_SET_DIR [--by-clearance]
"""
import collections
import csv
import sys

import numpy as np
import scipy.io
import scipy.signal

from cwru_manifest import CWRU_DIR

BPFO, BPFI = 3.5848, 5.4152  # 6205-cwru-de, shaft orders
DATA = CWRU_DIR + "/"  # the data set's folder: $SPALL_CWRU_DIR (see cwru_manifest.py)


def line_strength(x, fs, rpm):
    x = x[: int(fs)] - np.mean(x[: int(fs)])
    e = np.abs(scipy.signal.hilbert(x))
    a = np.abs(np.fft.rfft(e - e.mean()))
    step = fs / len(x) / (rpm / 60)
    out = []
    for c in [BPFO, BPFI, 1.0]:
        lo, hi, nb = int(np.floor(c * 0.97 / step)), int(np.ceil(c * 1.03 / step)), int(round(1 / step))
        background = np.median(np.r_[a[max(1, lo - nb):lo], a[hi + 1:hi + 1 + nb]])
        out.append(np.log(a[lo:hi + 1].max() / background))
    return out


sim, by_clearance = sys.argv[1], "--by-clearance" in sys.argv
res = collections.defaultdict(list)
for r in csv.DictReader(open(sim + "/manifest.csv")):
    if r["label"] == "healthy":
        continue
    f = line_strength(np.load(sim + "/" + r["file"]).astype(float), 12000, float(r["rpm"]))
    key = ("sim", r["group"], r["label"])
    if by_clearance:
        key += (f"clearance {2.5 * int(float(r['radial_clearance_m']) * 1e6 // 2.5)}+ um",)
    res[key].append(f)
rows = list(csv.DictReader(open(DATA + "MANIFEST.csv")))
healthy = next(r for r in rows if r["label"] == "healthy")
xh = scipy.io.loadmat(DATA + healthy["file"])[healthy["channel"]].ravel().astype(float)
rms_healthy = np.std(xh)
ratios = collections.defaultdict(list)
for r in rows:
    if r["label"] in ("outer_race", "inner_race"):
        x = scipy.io.loadmat(DATA + r["file"])[r["channel"]].ravel().astype(float)
        res[("real", r["group"], r["label"])].append(line_strength(x, 12000, float(r["rpm"])))
        ratios[r["group"]].append(rms_healthy / np.std(x))
for k, v in sorted(res.items()):
    print(k, len(v), "ln(peak/background) at BPFO %.2f BPFI %.2f 1x %.2f" % tuple(np.mean(v, axis=0)))
for g, v in sorted(ratios.items()):
    print(g, "healthy RMS / fault record RMS", " ".join(f"{x:.3f}" for x in v))
