"""Write the protocol-2 and protocol-3 manifests (real CWRU drive-end test sets; the simulated training set is made
by `spall dataset --preset cwru-de`) from the data set's MANIFEST.csv ($SPALL_CWRU_DIR, see cwru_manifest.py).

Protocol 2: the model is trained on the simulated set alone (simulated outer/inner race faults mixed with the first
half in time of the single healthy record, whose slices also form its healthy class). cwru-p2-test.csv is every real
fault recording (ball records are a label the 3-class model does not know and are reported apart) plus the second
half of the healthy record, which no training set ever sees.

Protocol 3: cwru-p3-size{K}-train.csv is the real inner and outer race records of fault size K (one group per
physical bearing); it is trained together with the simulated set, which brings the healthy class (first half).
cwru-p3-size{K}-realonly.csv is the same plus the healthy first half split in time into two groups (normal-a,
normal-b): the baseline without simulation. cwru-p3-size{K}-test.csv is the two other sizes' records (ball as
unknown label) plus the healthy second half.
Run from docs/protocols/: python3 make_cwru_p23.py [OUT_DIR]   (default: here, the committed manifests)
"""
from cwru_manifest import healthy_first_half_in_two_groups, healthy_second_half, out, out_dir_argument, rows, write

out_dir = out_dir_argument()

healthy_test = healthy_second_half()
write(out_dir, "cwru-p2-test.csv", [out(r) for r in rows if r["label"] != "healthy"] + [healthy_test])
for size in ["0.007", "0.014", "0.021"]:
    tag = size[2:]
    train = [out(r) for r in rows if r["label"] in ("inner_race", "outer_race") and r["fault_diameter_in"] == size]
    test = [out(r) for r in rows if r["label"] != "healthy" and r["fault_diameter_in"] != size]
    write(out_dir, f"cwru-p3-size{tag}-train.csv", train)
    write(out_dir, f"cwru-p3-size{tag}-realonly.csv", train + healthy_first_half_in_two_groups())
    write(out_dir, f"cwru-p3-size{tag}-test.csv", test + [healthy_test])
