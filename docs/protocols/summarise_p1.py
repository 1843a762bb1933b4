"""Per-fold and overall (summed confusion matrices) figures of protocol 1 from run_cwru_p1.sh's JSON output."""
import json
import sys

out = sys.argv[1]
for w in ["1", "0.5"]:
    total = None
    print(f"## window {w} s")
    for k in ["007", "014", "021"]:
        e = json.load(open(f"{out}/hold{k}-w{w}-eval.json"))
        t = json.load(open(f"{out}/hold{k}-w{w}-train.json"))
        c = e["overall"]["confusion"]
        m = c["counts"]
        total = m if total is None else [[a + b for a, b in zip(r, s)] for r, s in zip(total, m)]
        unk = e["overall"]["unknown_labels"]
        print(f"hold-out {k}: acc {100*e['overall']['accuracy']:.1f} %, balanced {100*e['overall']['balanced_accuracy']:.1f} %,"
              f" files {e['per_file']['correct']}/{e['per_file']['total']}, confusion {m} ({c['classes']}),"
              f" inner CV error {t['cross_validation']['mean_error']:.3f}, unknown {unk}")
        print(f"   best {json.dumps(t['best'])}")
    n = sum(map(sum, total))
    acc = sum(total[i][i] for i in range(len(total))) / n
    bal = sum(total[i][i] / sum(total[i]) for i in range(len(total)) if sum(total[i])) / len(total)
    print(f"overall: acc {100*acc:.1f} %, balanced {100*bal:.1f} %, confusion {total}, {n} windows")
