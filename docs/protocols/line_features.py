"""Cross-check (numpy/scipy, not the product): the line encoder's features (tolerance 1 %, background 2 orders, 5
harmonics, 0.5 s windows) averaged per real CWRU bearing (`real`) or per simulated group and label (a set's dir).
Usage, from docs/protocols/: python3 line_features.py real | python3 line_features.py SIMULATED_SET_DIR"""
import csv, sys, collections
import numpy as np, scipy.io, scipy.signal
from cwru_manifest import CWRU_DIR
O = dict(bpfo=3.5848, bpfi=5.4152, ftf=0.39828, bsf2=4.7135)
TOL, BG, H, W = 0.01, 2.0, 5, 0.5
D = CWRU_DIR + "/"  # the data set's folder: $SPALL_CWRU_DIR (see cwru_manifest.py)
def load_cwru(r):
    """A CWRU manifest row's signal at 12 kHz: the 48 kHz healthy record is low-passed at 6 kHz (DFT bins zeroed)
    and decimated by 4, as spall does."""
    x = scipy.io.loadmat(D + r["file"])[r["channel"]].ravel().astype(float)
    if float(r["sample_rate_hz"]) == 48000:
        X = np.fft.rfft(x); X[len(x)*6000//48000:] = 0; x = np.fft.irfft(X, len(x))[::4]
    return x
def spec(x, fs):
    x = x - x.mean()
    e = np.abs(scipy.signal.hilbert(x)); a = np.abs(np.fft.rfft(e - e.mean()))
    a = (a - a.min()) / a.max(); return a
def line(a, step, c, carrier):
    hw = TOL * carrier; near = max(1, round(c / step))
    lo = int(min(max(1, np.floor((c - hw) / step)), near)); hi = int(max(np.ceil((c + hw) / step), near))
    nb = max(1, round(BG / step))
    bg = np.r_[a[max(1, lo - nb):lo], a[hi + 1:hi + nb + 1]]
    return np.log((a[lo:hi + 1].max() + 1e-6) / (np.median(bg) + 1e-6))
def feats(x, fs, rpm):
    a = spec(x, fs); step = fs / len(x) / (rpm / 60)
    f = {}
    f['bpfo'] = [line(a, step, h * O['bpfo'], h * O['bpfo']) for h in range(1, H + 1)]
    f['bpfi'] = [line(a, step, h * O['bpfi'], h * O['bpfi']) for h in range(1, H + 1)]
    f['bpfi_sb'] = [max(line(a, step, h * O['bpfi'] - 1, h * O['bpfi']), line(a, step, h * O['bpfi'] + 1, h * O['bpfi'])) for h in range(1, H + 1)]
    f['shaft'] = [line(a, step, 1, 1), line(a, step, 2, 2)]
    return f
def windows(x, fs):
    n = int(W * fs); return [x[i:i + n] for i in range(0, len(x) - n + 1, n)]
def summary(name, fl):
    m = lambda k, i: np.mean([f[k][i] for f in fl])
    mx = lambda k: np.mean([max(f[k]) for f in fl])
    print(f"{name:40s} n={len(fl):4d} bpfo h1 {m('bpfo',0):.2f} h2 {m('bpfo',1):.2f} h3 {m('bpfo',2):.2f} max {mx('bpfo'):.2f} | bpfi h1 {m('bpfi',0):.2f} max {mx('bpfi'):.2f} sb {mx('bpfi_sb'):.2f} | 1x {m('shaft',0):.2f} 2x {m('shaft',1):.2f}")
if __name__ == "__main__":
    what = sys.argv[1]
    res = collections.defaultdict(list)
    if what == 'real':
        for r in csv.DictReader(open(D + "MANIFEST.csv")):
            x, fs = load_cwru(r), 12000
            if r['label'] == 'healthy':
                half = len(x) // 2
                for part, seg in (('train', x[:half]), ('test', x[half:])):
                    res['healthy-' + part] += [feats(w, fs, float(r['rpm'])) for w in windows(seg, fs)]
            else:
                res[r['group']] += [feats(w, fs, float(r['rpm'])) for w in windows(x, fs)]
    else:
        key = sys.argv[2] if len(sys.argv) > 2 else None
        for r in csv.DictReader(open(what + "/manifest.csv")):
            x = np.load(what + "/" + r["file"]).astype(float)
            k = (r['group'], r['label']) + ((key + ' ' + r.get(key, '')[:4],) if key else ())
            res[' '.join(k)] += [feats(w, 12000, float(r['rpm'])) for w in windows(x, 12000)]
    for k in sorted(res): summary(k, res[k])
