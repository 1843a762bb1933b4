"""Shared by the protocol scripts: where the CWRU data set is, its drive-end records (its MANIFEST.csv), the split in
time of the single healthy record, and the manifest writer (columns spall's `--data` reads).

The data set is found through SPALL_CWRU_DIR (default ../shared/data/cwru; a relative path is taken from the project
root). A manifest names each record relative to the manifest's own folder when the setting is relative (the committed
manifests here: ../../../shared/data/cwru/...), by its absolute path when the setting is absolute."""
import csv
import os
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
CWRU_SETTING = os.environ.get("SPALL_CWRU_DIR") or "../shared/data/cwru"
CWRU_DIR = os.path.normpath(os.path.join(ROOT, CWRU_SETTING))
if not os.path.isfile(os.path.join(CWRU_DIR, "MANIFEST.csv")):
    sys.exit(f"no MANIFEST.csv in {CWRU_DIR}: set SPALL_CWRU_DIR to the folder of the CWRU data set")

HEALTHY_S = 243938 / 48000.0  # normal_0_97.mat, X097_DE_time
HALF_S = round(HEALTHY_S / 2, 3)
INNER_SPLIT_S = round(HALF_S / 2, 3)
COLUMNS = ["file", "label", "group", "rpm", "sample_rate_hz", "channel", "geometry", "start_s", "end_s",
           "load_hp", "fault_diameter_in"]

rows = list(csv.DictReader(open(os.path.join(CWRU_DIR, "MANIFEST.csv"))))
healthy = [r for r in rows if r["label"] == "healthy"]
assert len(healthy) == 1


def out(r, **kw):
    """One manifest row for record `r`, with the bearing; `kw` overrides columns. `file` is the record's name in the
    data set until `write` places it."""
    d = {c: r.get(c, "") for c in COLUMNS}
    d["geometry"] = "6205-cwru-de"
    d.update(kw)
    return d


def record_path(name, manifest_dir):
    """How a manifest in `manifest_dir` names the data set's record `name`."""
    path = os.path.join(CWRU_DIR, name)
    return path if os.path.isabs(CWRU_SETTING) else os.path.relpath(path, os.path.abspath(manifest_dir))


def write(out_dir, name, data):
    """Write manifest `name` into `out_dir` (made if missing)."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, name), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows([dict(d, file=record_path(d["file"], out_dir)) for d in data])


def out_dir_argument():
    """The output folder of the manifest writers: their first argument, default the working folder."""
    return sys.argv[1] if len(sys.argv) > 1 else "."


def healthy_first_half_in_two_groups():
    """The healthy record's first half, split in time into groups normal-a and normal-b (inner validation)."""
    return [out(healthy[0], group="normal-a", start_s="0", end_s=str(INNER_SPLIT_S)),
            out(healthy[0], group="normal-b", start_s=str(INNER_SPLIT_S), end_s=str(HALF_S))]


def healthy_second_half():
    """The healthy record's second half, the only healthy data any test set holds."""
    return out(healthy[0], group="normal-test", start_s=str(HALF_S), end_s="")
