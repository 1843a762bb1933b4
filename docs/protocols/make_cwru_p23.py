"""Write the protocol-2 and protocol-3 manifests (real CWRU drive-end test sets; the simulated training set is made
by `spall dataset --preset cwru-de`) from ../shared/data/cwru/MANIFEST.csv.

Protocol 2: the model is trained on the simulated set alone (simulated outer/inner race faults mixed with the first
half in time of the single healthy record, whose slices also form its healthy class). cwru-p2-test.csv is every real
fault recording (ball records are a label the 3-class model does not know and are reported apart) plus the second
half of the healthy record, which no training set ever sees.

Protocol 3: cwru-p3-size{K}-train.csv is the real inner and outer race records of fault size K (one group per
physical bearing); it is trained together with the simulated set, which brings the healthy class (first half).
cwru-p3-size{K}-realonly.csv is the same plus the healthy first half split in time into two groups (normal-a,
normal-b): the baseline without simulation. cwru-p3-size{K}-test.csv is the two other sizes' records (ball as
unknown label) plus the healthy second half.
Run from docs/protocols/: python3 make_cwru_p23.py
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


def write(name, data):
    with open(name, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(data)


healthy_test = out(healthy[0], group="normal-test", start_s=str(HALF_S), end_s="")
write("cwru-p2-test.csv", [out(r) for r in rows if r["label"] != "healthy"] + [healthy_test])
for size in ["0.007", "0.014", "0.021"]:
    tag = size[2:]
    train = [out(r) for r in rows if r["label"] in ("inner_race", "outer_race") and r["fault_diameter_in"] == size]
    test = [out(r) for r in rows if r["label"] != "healthy" and r["fault_diameter_in"] != size]
    write(f"cwru-p3-size{tag}-train.csv", train)
    write(f"cwru-p3-size{tag}-realonly.csv",
          train + [out(healthy[0], group="normal-a", start_s="0", end_s=str(INNER_SPLIT_S)),
                   out(healthy[0], group="normal-b", start_s=str(INNER_SPLIT_S), end_s=str(HALF_S))])
    write(f"cwru-p3-size{tag}-test.csv", test + [healthy_test])
