"""Write the protocol-1 manifests (nested CV on real CWRU drive-end data) from ../shared/data/cwru/MANIFEST.csv.

Outer fold k holds out fault size k: train on the inner/outer race records of the two other sizes plus the first
half (in time) of the single healthy record, split in time into two groups (normal-a, normal-b) for the inner
leave-one-group-out; test on size k's inner/outer race records, its ball records (a label the 3-class model does
not know, reported apart) and the second half of the healthy record, which no training set ever sees.
Run from docs/protocols/: python3 make_cwru_p1.py
"""
import csv

DATA = "../../../shared/data/cwru/"
HEALTHY_S = 243938 / 48000.0  # normal_0_97.mat, X097_DE_time
HALF_S = round(HEALTHY_S / 2, 3)
INNER_SPLIT_S = round(HALF_S / 2, 3)
COLUMNS = ["file", "label", "group", "rpm", "sample_rate_hz", "channel", "geometry", "start_s", "end_s",
           "load_hp", "fault_diameter_in"]

rows = list(csv.DictReader(open(DATA + "MANIFEST.csv")))
healthy = [r for r in rows if r["label"] == "healthy"]
assert len(healthy) == 1


def out(r, **kw):
    d = {c: r.get(c, "") for c in COLUMNS}
    d["file"] = DATA + r["file"]
    d["geometry"] = "6205-cwru-de"
    d.update(kw)
    return d


for size in ["0.007", "0.014", "0.021"]:
    tag = size[2:]
    train = [out(r) for r in rows if r["label"] in ("inner_race", "outer_race") and r["fault_diameter_in"] != size]
    train += [out(healthy[0], group="normal-a", start_s="0", end_s=str(INNER_SPLIT_S)),
              out(healthy[0], group="normal-b", start_s=str(INNER_SPLIT_S), end_s=str(HALF_S))]
    test = [out(r) for r in rows if r["label"] != "healthy" and r["fault_diameter_in"] == size]
    test += [out(healthy[0], group="normal-test", start_s=str(HALF_S), end_s="")]
    for name, data in [("train", train), ("test", test)]:
        with open(f"cwru-p1-hold{tag}-{name}.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
            w.writeheader()
            w.writerows(data)
