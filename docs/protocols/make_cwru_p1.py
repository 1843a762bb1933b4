"""Write the protocol-1 manifests (nested CV on real CWRU drive-end data) from the data set's MANIFEST.csv
($SPALL_CWRU_DIR, see cwru_manifest.py).

Outer fold k holds out fault size k: train on the inner/outer race records of the two other sizes plus the first
half (in time) of the single healthy record, split in time into two groups (normal-a, normal-b) for the inner
leave-one-group-out; test on size k's inner/outer race records, its ball records (a label the 3-class model does
not know, reported apart) and the second half of the healthy record, which no training set ever sees.
Run from docs/protocols/: python3 make_cwru_p1.py [OUT_DIR]   (default: here, the committed manifests)
"""
from cwru_manifest import healthy_first_half_in_two_groups, healthy_second_half, out, out_dir_argument, rows, write

out_dir = out_dir_argument()

for size in ["0.007", "0.014", "0.021"]:
    tag = size[2:]
    train = [out(r) for r in rows if r["label"] in ("inner_race", "outer_race") and r["fault_diameter_in"] != size]
    train += healthy_first_half_in_two_groups()
    test = [out(r) for r in rows if r["label"] != "healthy" and r["fault_diameter_in"] == size]
    test += [healthy_second_half()]
    write(out_dir, f"cwru-p1-hold{tag}-train.csv", train)
    write(out_dir, f"cwru-p1-hold{tag}-test.csv", test)
