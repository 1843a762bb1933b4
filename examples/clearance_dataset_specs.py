"""Specs for the dataset-level clearance table (a cross-check, not the product): the cwru-de preset's two groups with
the radial clearance fixed per spec (0, 2.5, 5, 10, 20 um), speeds 1797 and 1730 rpm, one record per configuration
(36 per group), no healthy class, for each static load path of the rig (the preset's own rig written out as a
[rig] table). Usage, from the project root: python3 examples/clearance_dataset_specs.py OUT_DIR
"""
import os
import re
import sys

out_dir = sys.argv[1]
os.makedirs(out_dir, exist_ok=True)
preset = open("src/dataset/presets/cwru-de.toml").read()
body = preset[preset.index('name = "cwru-de"'):]
# The preset names its healthy record; a spec file gives its path: the CWRU data set's, $SPALL_CWRU_DIR.
cwru = os.environ.get("SPALL_CWRU_DIR") or "../shared/data/cwru"
healthy = os.path.abspath(os.path.join(cwru, "normal_0_97.mat"))
assert 'file = "normal_0_97.mat"' in body, "the preset's healthy file line changed"
body = body.replace('file = "normal_0_97.mat"', f'file = "{healthy}"')
body = body.replace("samples_per_configuration = 2", "samples_per_configuration = 1")
body = body.replace("speeds_rpm = [1797.0, 1772.0, 1750.0, 1730.0]", "speeds_rpm = [1797.0, 1730.0]")
body = body.replace("healthy_samples = 48", "healthy_samples = 0")
rig = """[rig]
housing_mass_kg = 3.2
shaft_mass_kg = 0.32
housing_stiffness_n_per_m = 1.9e8
shaft_stiffness_n_per_m = 1.0e8
housing_damping_n_s_per_m = 2500.0
shaft_damping_n_s_per_m = 800.0
linearised_bearing_stiffness_n_per_m = 4.25e7
static_load_path = "%s"

"""
for path in ["shared_with_housing", "through_bearing"]:
    for c_um in ["0.0", "2.5", "5.0", "10.0", "20.0"]:
        text, n = re.subn(r"radial_clearance_m = \[0.0, 2.5e-6\]", f"radial_clearance_m = {c_um}e-6", body)
        assert n == 2, "the preset's clearance lines changed"
        i = text.index("[[healthy]]")  # tables before the arrays of tables
        open(f"{out_dir}/{path}_{c_um}.toml", "w").write(text[:i] + rig % path + text[i:])
