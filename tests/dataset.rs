//! Simulated training sets: determinism, shards and their merge, healthy mixing, and spec errors naming the field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use spall::dataset::{generate, merge_shards, DatasetError, DatasetSpec, DatasetValidSpec, GenerateOptions, Shard};
use spall::domain::FaultLabel;
use spall::formats::manifest::Manifest;

/// The real healthy baseline's first 4 s (192,000 samples at 48 kHz), cut by `tests/fixtures/make_cuts.py`.
const HEALTHY_CUT: &str = "tests/fixtures/cwru/normal_0_97.mat";

/// A small spec: two groups on the CWRU bearing, 0.25 s at 12 kHz, mixed with the real healthy baseline's cut.
const SMALL_SPEC: &str = r#"
name = "small"
seed = 7
bearing = "6205-cwru-de"
contact = { law = "dry_hertz", damping_n_s_per_m = 20.0 }
duration_s = 0.25
sample_rate_hz = 12000.0
settling_s = 0.02
samples_per_configuration = 2

[[healthy]]
file = "tests/fixtures/cwru/normal_0_97.mat"
channel = "X097_DE_time"
sample_rate_hz = 48000.0
rpm = 1796.0
part = "first_half"

[[groups]]
name = "g1"
faults = ["outer_race", "inner_race"]
speeds_rpm = [1797.0]
static_loads_n = [300.0]
spans_deg = [1.8]
depth_ratios = [0.9]
unbalance_kg_m = [1.0e-5, 1.0e-4]
misalignment_force_n = [0.0, 10.0]
cage_slip = true
snr_db = [0.0, 10.0]
healthy_rms_ratio = [0.5, 2.0]
healthy_samples = 2

[[groups]]
name = "g2"
faults = ["ball"]
speeds_rpm = [1750.0]
static_loads_n = [500.0]
spans_deg = [8.0]
depth_ratios = [0.3]
looseness_force_n = 5.0
rig_stiffness_scale = [0.6, 0.8]
snr_db = 5.0
healthy_rms_ratio = 1.0
healthy_samples = 1
"#;

fn small_spec() -> DatasetSpec {
    DatasetSpec::from_toml("small", SMALL_SPEC).unwrap()
}

/// A spec checked as `generate` takes it.
fn checked(text: &str) -> DatasetValidSpec {
    DatasetSpec::from_toml("spec", text).unwrap().check().unwrap()
}

fn options(out_dir: &Path, shard: Shard) -> GenerateOptions {
    GenerateOptions { base_dir: PathBuf::from("."), out_dir: out_dir.to_path_buf(), shard, threads: 2 }
}

fn no_progress(_: u64, _: u64) {}

/// Every file under `dir` (relative path -> bytes), leaving out the summaries, whose wall time differs run to run.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).unwrap().display().to_string();
                if !rel.starts_with("summary") {
                    out.insert(rel, std::fs::read(&path).unwrap());
                }
            }
        }
    }
    out
}

#[test]
fn same_spec_and_seed_give_byte_identical_output_and_shards_merge_to_it() {
    let spec = checked(SMALL_SPEC);
    let cancel = AtomicBool::new(false);
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let summary = generate(&spec, &options(a.path(), Shard::WHOLE), &no_progress, &cancel).unwrap();
    // 2 faults x 2 repeats + 2 healthy in g1; 1 x 2 + 1 in g2.
    assert_eq!(summary.records, 9);
    assert_eq!(summary.per_label[&FaultLabel::Healthy], 3);
    assert_eq!(summary.per_group["g2"], 3);
    // A different thread count must not change a byte.
    let mut single = options(b.path(), Shard::WHOLE);
    single.threads = 1;
    generate(&spec, &single, &no_progress, &cancel).unwrap();
    let whole = tree(a.path());
    assert_eq!(whole, tree(b.path()), "two runs of one spec differ");

    // Three shards in separate folders, merged, give the same manifest and signals.
    let parts: Vec<tempfile::TempDir> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    for (k, part) in parts.iter().enumerate() {
        let s =
            generate(&spec, &options(part.path(), Shard::new(k as u32, 3).unwrap()), &no_progress, &cancel).unwrap();
        assert_eq!(s.records, [3, 3, 3][k]);
        assert!(!part.path().join("manifest.csv").exists(), "a shard never writes the whole set's manifest");
    }
    let merged = tempfile::tempdir().unwrap();
    let part_dirs: Vec<PathBuf> = parts.iter().map(|p| p.path().to_path_buf()).collect();
    let merged_summary = merge_shards(&part_dirs, merged.path()).unwrap();
    assert_eq!(merged_summary.records, 9);
    let merged_tree = tree(merged.path());
    for (file, bytes) in &whole {
        assert_eq!(merged_tree.get(file), Some(bytes), "{file} differs after merging shards");
    }

    // A missing shard is an error that names it.
    let err = merge_shards(&part_dirs[..2], tempfile::tempdir().unwrap().path()).unwrap_err();
    assert!(err.to_string().contains("2/3"), "{err}");
}

/// Fault records whose bearing carries no ball at rest are counted in the summary (and merged across shards); sending
/// the load through the bearing gives them a load zone again.
#[test]
fn fault_records_without_a_loaded_ball_are_counted() {
    let cancel = AtomicBool::new(false);
    let floating = SMALL_SPEC
        .replace("misalignment_force_n = [0.0, 10.0]", "misalignment_force_n = 0.0\nradial_clearance_m = 1.0e-5");
    // With nothing to excite the housing, such a record is silent: an error that says why.
    let spec = checked(&floating);
    let err = generate(&spec, &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE), &no_progress, &cancel);
    let text = err.unwrap_err().to_string();
    assert!(text.contains("no ball is loaded") && text.contains("through_bearing") && text.contains("g1"), "{text}");
    // A loose housing makes a signal, but the spalls leave no trace: counted.
    let loose = floating.replace("radial_clearance_m = 1.0e-5", "radial_clearance_m = 1.0e-5\nlooseness_force_n = 5.0");
    let spec = checked(&loose);
    let dir = tempfile::tempdir().unwrap();
    let summary = generate(&spec, &options(dir.path(), Shard::WHOLE), &no_progress, &cancel).unwrap();
    // g1's 4 outer/inner race records at 300 N shared with the housing float in 10 um; g2's ball records are loaded.
    assert_eq!(summary.fault_records_without_loaded_balls, 4, "{summary:?}");
    let parts: Vec<tempfile::TempDir> = (0..2).map(|_| tempfile::tempdir().unwrap()).collect();
    for (k, part) in parts.iter().enumerate() {
        generate(&spec, &options(part.path(), Shard::new(k as u32, 2).unwrap()), &no_progress, &cancel).unwrap();
    }
    let part_dirs: Vec<PathBuf> = parts.iter().map(|p| p.path().to_path_buf()).collect();
    let merged = merge_shards(&part_dirs, tempfile::tempdir().unwrap().path()).unwrap();
    assert_eq!(merged.fault_records_without_loaded_balls, 4);

    // A [rig] table may name only what differs from the Paderborn rig.
    let rig = "\n[rig]\nstatic_load_path = \"through_bearing\"\n\n[[healthy]]";
    let through = loose.replacen("\n[[healthy]]", rig, 1);
    let spec = checked(&through);
    let summary = generate(&spec, &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE), &no_progress, &cancel);
    assert_eq!(summary.unwrap().fault_records_without_loaded_balls, 0);
    assert_eq!(small_spec().record_count(), 9);
    let default = generate(&checked(SMALL_SPEC), &options(dir.path(), Shard::WHOLE), &no_progress, &cancel).unwrap();
    assert_eq!(default.fault_records_without_loaded_balls, 0, "no clearance: every fault record is loaded");
}

#[test]
fn manifest_rows_carry_the_fault_parameters_and_read_back() {
    let spec = checked(SMALL_SPEC);
    let dir = tempfile::tempdir().unwrap();
    generate(&spec, &options(dir.path(), Shard::WHOLE), &no_progress, &AtomicBool::new(false)).unwrap();
    let manifest = Manifest::load(&dir.path().join("manifest.csv")).unwrap();
    assert_eq!(manifest.entries.len(), 9);
    for entry in &manifest.entries {
        let recording = manifest.load_recording(entry, &Default::default()).unwrap();
        assert_eq!(recording.samples.len(), 3000, "{}", entry.file);
        assert!(recording.samples.iter().all(|v| v.is_finite()));
        let source = entry.metadata_value("source").unwrap();
        if entry.label == spall::domain::FaultLabel::Healthy {
            assert_eq!(source, "real_healthy");
            // The first half of the healthy record only: the cut's 192,000 samples at 48 kHz, half is 2 s.
            let start: f64 = entry.metadata_value("healthy_start_s").unwrap().parse().unwrap();
            assert!(start + 0.25 <= 2.0 + 1e-9, "healthy segment at {start} s passes the first half");
        } else {
            assert_eq!(source, "simulated");
            let depth: f64 = entry.metadata_value("depth_m").unwrap().parse().unwrap();
            let max: f64 = entry.metadata_value("max_depth_m").unwrap().parse().unwrap();
            let ratio: f64 = entry.metadata_value("depth_ratio").unwrap().parse().unwrap();
            assert!((depth - ratio * max).abs() <= 1e-12 + 1e-9 * max, "{depth} vs {ratio} x {max}");
            assert_eq!(entry.metadata_value("healthy_file").unwrap(), HEALTHY_CUT);
        }
    }
    // The two groups mix their healthy background from disjoint slices of the healthy record.
    let starts = |group: &str| -> Vec<f64> {
        manifest
            .entries
            .iter()
            .filter(|e| e.group == group)
            .filter_map(|e| e.metadata_value("healthy_start_s").and_then(|v| v.parse().ok()))
            .collect()
    };
    let g1_max = starts("g1").into_iter().fold(0.0f64, f64::max);
    let g2_min = starts("g2").into_iter().fold(f64::INFINITY, f64::min);
    assert!(g1_max + 0.25 <= g2_min + 1e-9, "group slices overlap: g1 up to {g1_max} s, g2 from {g2_min} s");
}

#[test]
fn bad_specs_name_the_field() {
    let cases: [(&str, &str, &str); 6] = [
        ("spans_deg = [1.8]", "spans_deg = [0.0]", "groups[0].spans_deg[0]"),
        ("spans_deg = [1.8]", "spans_deg = [400.0]", "groups[0].spans_deg[0]"),
        ("depth_ratios = [0.9]", "depth_ratios = [1.5]", "groups[0].depth_ratios[0]"),
        ("snr_db = [0.0, 10.0]", "snr_db = [10.0, 0.0]", "groups[0].snr_db"),
        ("duration_s = 0.25", "duration_s = -1.0", "duration_s"),
        ("samples_per_configuration = 2", "samples_per_configuration = 0", "samples_per_configuration"),
    ];
    let base = SMALL_SPEC.to_string();
    for (from, to, field) in cases {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base, "case {field}: '{from}' not found in the spec text");
        let err = DatasetSpec::from_toml("case", &text).and_then(|s| s.check()).unwrap_err();
        assert!(err.to_string().contains(field), "expected '{field}' in: {err}");
    }
    let unknown = DatasetSpec::from_toml("case", &format!("{base}\nwobble = 3\n")).unwrap_err();
    assert!(unknown.to_string().contains("wobble"), "{unknown}");
    let preset = DatasetSpec::preset("nope").unwrap_err();
    assert!(matches!(preset, DatasetError::UnknownPreset { .. }) && preset.to_string().contains("cwru-de"));
    // A seed a set's TOML copy cannot hold is refused by name, not when the copy is written.
    let mut spec = small_spec();
    spec.seed = spall::dataset::MAX_SEED + 1;
    let err = spec.check().unwrap_err();
    assert!(matches!(&err, DatasetError::Field { field, .. } if field == "seed"), "{err}");
    spec.seed = spall::dataset::MAX_SEED;
    assert!(spec.check().is_ok() && spec.to_toml().is_ok());
}

#[test]
fn a_missing_healthy_file_and_a_negative_mass_are_errors_naming_the_field() {
    let mut spec = small_spec();
    spec.healthy[0].file = PathBuf::from("no/such/healthy.mat");
    let err = generate(
        &spec.check().unwrap(),
        &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE),
        &no_progress,
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(err.to_string().contains("healthy[0].file"), "{err}");

    let mut spec = small_spec();
    spec.rig.housing_mass_kg = -1.0;
    let err = generate(
        &spec.check().unwrap(),
        &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE),
        &no_progress,
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(err.to_string().contains("housing_mass_kg"), "{err}");
}

#[test]
fn presets_parse_and_check() {
    for name in DatasetSpec::preset_names() {
        let spec = DatasetSpec::preset(name).unwrap();
        spec.check().unwrap();
        assert!(spec.record_count() > 0);
        // The copy written beside a set parses back to the same spec.
        assert_eq!(DatasetSpec::from_toml(name, &spec.to_toml().unwrap()).unwrap(), spec);
    }
}

#[test]
fn cancelling_stops_a_run_and_leaves_no_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let err = generate(&checked(SMALL_SPEC), &options(dir.path(), Shard::WHOLE), &no_progress, &AtomicBool::new(true))
        .unwrap_err();
    assert!(matches!(err, DatasetError::Cancelled));
    assert!(!dir.path().join("manifest.csv").exists());
}

fn column(manifest: &Manifest, label: FaultLabel, name: &str) -> Vec<String> {
    manifest
        .entries
        .iter()
        .filter(|e| e.label == label)
        .map(|e| e.metadata_value(name).unwrap_or_default().to_string())
        .collect()
}

/// A group's outer race positions are configurations of its outer race faults, and each record's position is in
/// the manifest; without them the spall stays within 15 degrees of the load zone's centre.
#[test]
fn outer_race_positions_are_configurations_recorded_per_record() {
    let text = SMALL_SPEC.replacen(
        "depth_ratios = [0.9]",
        "depth_ratios = [0.9]\nouter_race_position_deg = [0.0, 90.0, [170.0, 180.0]]",
        1,
    );
    let spec = checked(&text);
    // g1: 3 positions x 2 repeats of outer race, 2 inner race, 2 healthy; g2: 2 ball, 1 healthy.
    assert_eq!(spec.record_count(), 13);
    let dir = tempfile::tempdir().unwrap();
    let summary = generate(&spec, &options(dir.path(), Shard::WHOLE), &no_progress, &AtomicBool::new(false)).unwrap();
    assert_eq!((summary.records, summary.per_label[&FaultLabel::OuterRace]), (13, 6));
    let manifest = Manifest::load(&dir.path().join("manifest.csv")).unwrap();
    let positions: Vec<f64> = column(&manifest, FaultLabel::OuterRace, "outer_race_position_deg")
        .iter()
        .map(|p| p.parse().unwrap())
        .collect();
    assert_eq!(positions[..4], [0.0, 0.0, 90.0, 90.0]);
    assert!(
        positions[4..].iter().all(|p| (170.0..=180.0).contains(p)) && positions[4] != positions[5],
        "{positions:?}"
    );
    for label in [FaultLabel::InnerRace, FaultLabel::Ball, FaultLabel::Healthy] {
        assert!(column(&manifest, label, "outer_race_position_deg").iter().all(String::is_empty), "{label}");
    }

    let dir = tempfile::tempdir().unwrap();
    generate(&checked(SMALL_SPEC), &options(dir.path(), Shard::WHOLE), &no_progress, &AtomicBool::new(false)).unwrap();
    let manifest = Manifest::load(&dir.path().join("manifest.csv")).unwrap();
    let default: Vec<f64> = column(&manifest, FaultLabel::OuterRace, "outer_race_position_deg")
        .iter()
        .map(|p| p.parse().unwrap())
        .collect();
    assert_eq!(default.len(), 2);
    assert!(default.iter().all(|p| p.abs() <= 15.0) && default[0] != default[1], "{default:?}");
}

#[test]
fn bad_outer_race_positions_name_the_field() {
    let cases = [
        ("[200.0]", "groups[0].outer_race_position_deg[0]"),
        ("[90.0, -5.0]", "groups[0].outer_race_position_deg[1]"),
        ("[[90.0, 10.0]]", "low <= high"),
        ("[]", "at least one position"),
    ];
    for (value, says) in cases {
        let text = SMALL_SPEC.replacen(
            "depth_ratios = [0.9]",
            &format!("depth_ratios = [0.9]\nouter_race_position_deg = {value}"),
            1,
        );
        let err = DatasetSpec::from_toml("case", &text).and_then(|s| s.check()).unwrap_err();
        assert!(err.to_string().contains(says), "{value}: expected '{says}' in: {err}");
    }
    let ball = SMALL_SPEC.replacen("depth_ratios = [0.3]", "depth_ratios = [0.3]\nouter_race_position_deg = [90.0]", 1);
    let err = DatasetSpec::from_toml("case", &ball).and_then(|s| s.check()).unwrap_err();
    assert!(
        err.to_string().contains("groups[1].outer_race_position_deg") && err.to_string().contains("outer_race faults"),
        "{err}"
    );
}

/// A healthy source's `start_s`/`end_s` select a time range of the record, `part` then halves it, and the manifest
/// says where in the record each healthy segment starts.
#[test]
fn healthy_sources_take_a_time_range() {
    let source = &small_spec().healthy[0];
    let opts = spall::formats::ReadOptions { channel: source.channel.clone(), ..Default::default() };
    let recording = spall::formats::read_recording(&source.file, &opts).unwrap();
    let length_s = recording.samples.len() as f64 / source.sample_rate_hz.unwrap();
    let ranged = |part: &str, range: &str| {
        SMALL_SPEC.replacen("part = \"first_half\"", &format!("part = \"{part}\"\n{range}"), 1)
    };
    // The range is a fifth to nine tenths of the record; each part of it must hold both groups' slices.
    let (start_s, end_s) = (0.2 * length_s, 0.9 * length_s);
    let middle_s = (start_s + end_s) / 2.0;
    for (part, from_s, to_s) in
        [("all", start_s, end_s), ("second_half", middle_s, end_s), ("first_half", start_s, middle_s)]
    {
        let spec = checked(&ranged(part, &format!("start_s = {start_s}\nend_s = {end_s}")));
        let dir = tempfile::tempdir().unwrap();
        generate(&spec, &options(dir.path(), Shard::WHOLE), &no_progress, &AtomicBool::new(false)).unwrap();
        let manifest = Manifest::load(&dir.path().join("manifest.csv")).unwrap();
        let starts: Vec<f64> = manifest
            .entries
            .iter()
            .filter_map(|e| e.metadata_value("healthy_start_s").filter(|s| !s.is_empty()))
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(starts.len(), 9, "every record mixes or is a healthy segment");
        for start in starts {
            assert!(start >= from_s - 1e-3 && start + 0.25 <= to_s + 1e-3, "{part}: segment at {start} s");
        }
    }
    let past_the_end = format!("end_s = {}", 2.0 * length_s);
    let err = generate(
        &checked(&ranged("all", &past_the_end)),
        &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE),
        &no_progress,
        &AtomicBool::new(false),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("healthy[0].end_s") && err.contains(&format!("{length_s:.4} s long")), "{err}");
    for (range, says) in [
        ("start_s = -1.0", "healthy[0].start_s"),
        ("start_s = 4.0\nend_s = 2.0", "healthy[0].end_s"),
        ("end_s = 0.0", "healthy[0].end_s"),
    ] {
        let err = DatasetSpec::from_toml("case", &ranged("all", range)).and_then(|s| s.check()).unwrap_err();
        assert!(err.to_string().contains(says), "{range}: {err}");
    }
}

/// A bearing is written in a spec as everywhere else: a preset, "Z,ball_mm,pitch_mm[,contact_deg]" or a table in mm
/// and degrees; the metre/radian table of older specs still loads and is written back as it was.
#[test]
fn a_spec_takes_every_bearing_form_and_old_specs_still_load() {
    let de = spall::bearing::BearingGeometry::preset("6205-cwru-de").unwrap();
    let old = "bearing = { rolling_elements = 9, ball_diameter_m = 0.00794004, pitch_diameter_m = 0.0390398 }";
    let forms = [
        "bearing = \"9,7.94004,39.0398\"",
        "bearing = { rolling_elements = 9, ball_diameter_mm = 7.94004, pitch_diameter_mm = 39.0398 }",
        old,
    ];
    for form in forms {
        let spec = DatasetSpec::from_toml("form", &SMALL_SPEC.replacen("bearing = \"6205-cwru-de\"", form, 1)).unwrap();
        let bearing = spec.check().unwrap_or_else(|e| panic!("{form}: {e}")).bearing();
        assert_eq!(bearing.rolling_elements(), 9);
        assert!((bearing.ball_diameter_m() - de.ball_diameter_m()).abs() < 1e-12, "{form}");
        assert!((bearing.pitch_diameter_m() - de.pitch_diameter_m()).abs() < 1e-12, "{form}");
        assert_eq!(DatasetSpec::from_toml("again", &spec.to_toml().unwrap()).unwrap(), spec, "{form}");
    }
    let old_spec = DatasetSpec::from_toml("old", &SMALL_SPEC.replacen("bearing = \"6205-cwru-de\"", old, 1)).unwrap();
    assert!(old_spec.to_toml().unwrap().contains("ball_diameter_m = 0.00794004"));
    for (form, says) in [
        ("bearing = \"9,7.94\"", "Z,ball_mm,pitch_mm[,contact_deg]"),
        ("bearing = \"6309\"", "known presets are"),
        ("bearing = { rolling_elements = 9, ball_mm = 7.94, pitch_diameter_mm = 39.04 }", "ball_diameter_mm"),
    ] {
        let text = SMALL_SPEC.replacen("bearing = \"6205-cwru-de\"", form, 1);
        let err = DatasetSpec::from_toml("bad", &text).and_then(|s| s.check()).unwrap_err().to_string();
        assert!(err.contains("bearing") && err.contains(says), "{form}: {err}");
    }
}

/// A healthy source's isolated spikes are bridged before it is mixed or used as the healthy class (no output record
/// carries them), and a source with a dropout is refused with the field, the count and where the first one is.
#[test]
fn healthy_sources_are_cleaned_of_spikes_and_refused_with_a_dropout() {
    let source = &small_spec().healthy[0];
    let opts = spall::formats::ReadOptions { channel: source.channel.clone(), ..Default::default() };
    let clean = spall::formats::read_recording(&source.file, &opts).unwrap().samples;
    let rms = (clean.iter().map(|x| x * x).sum::<f64>() / clean.len() as f64).sqrt();
    let dir = tempfile::tempdir().unwrap();
    let spec_for = |samples: &[f64], name: &str| {
        let file = dir.path().join(name);
        spall::formats::npy::write_npy(&file, samples, spall::formats::npy::NpyDtype::F64).unwrap();
        let text = SMALL_SPEC
            .replacen(
                "file = \"tests/fixtures/cwru/normal_0_97.mat\"",
                &format!("file = {:?}", file.display().to_string()),
                1,
            )
            .replacen("channel = \"X097_DE_time\"\n", "", 1);
        checked(&text)
    };

    let mut spiked = clean.clone();
    for k in 0..5 {
        spiked[10_000 + k * 17_000] = 1e6 * rms;
    }
    let out = tempfile::tempdir().unwrap();
    generate(
        &spec_for(&spiked, "spiked.npy"),
        &options(out.path(), Shard::WHOLE),
        &no_progress,
        &AtomicBool::new(false),
    )
    .unwrap();
    let manifest = Manifest::load(&out.path().join("manifest.csv")).unwrap();
    let limits = spall::formats::ReadLimits::default();
    for entry in &manifest.entries {
        let record = manifest.load_recording(entry, &limits).unwrap();
        let peak = record.samples.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(peak < 1e3 * rms, "{}: a peak of {peak} (healthy RMS {rms})", entry.file);
    }

    let mut dropped = clean.clone();
    let (at, len) = (48_000, 480);
    dropped[at..at + len].iter_mut().for_each(|x| *x = 0.25);
    let err = generate(
        &spec_for(&dropped, "dropped.npy"),
        &options(tempfile::tempdir().unwrap().path(), Shard::WHOLE),
        &no_progress,
        &AtomicBool::new(false),
    )
    .unwrap_err();
    match &err {
        DatasetError::HealthyDropout { index: 0, dropouts: 1, first_start_s, first_len_s, .. } => {
            assert!((first_start_s - 1.0).abs() < 1e-3 && (first_len_s - 0.01).abs() < 1e-3, "{err}");
        }
        other => panic!("expected a dropout refusal, got {other}"),
    }
    let message = err.to_string();
    assert!(message.contains("healthy[0].file") && message.contains("healthy[0].start_s"), "{message}");
}
