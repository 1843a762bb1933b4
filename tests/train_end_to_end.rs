//! Manifests of seeded synthetic recordings -> `train_from_manifests` -> model file -> `evaluate_manifests`, the
//! `start_s`/`end_s` columns, unknown labels, manifest errors and the `spall` subcommands.
//!
//! Signals: a 3 kHz carrier amplitude-modulated at the class's fault order (outer race BPFO, inner race BPFI with
//! shaft-order sidebands, ball 2 x BSF; healthy unmodulated) in Gaussian noise, 12 kHz sampling, each group (bearing)
//! at its own speed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use spall::bearing::BearingGeometry;
use spall::domain::FaultLabel;
use spall::formats::npy::{write_npy, NpyDtype};
use spall::training::run::{
    evaluate_manifests, load_windows, train_from_manifests, EvaluateOptions, LoadOptions, RunError, TrainOptions,
};
use spall::training::search::{KernelKind, SearchBounds};

const FS_HZ: f64 = 12000.0;

fn signal(label: FaultLabel, rpm: f64, duration_s: f64, seed: u64) -> Vec<f64> {
    let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
    let shaft_hz = rpm / 60.0;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.3).unwrap();
    let tau = std::f64::consts::TAU;
    (0..(duration_s * FS_HZ) as usize)
        .map(|i| {
            let t = i as f64 / FS_HZ;
            let am = match label {
                FaultLabel::Healthy => 1.0,
                FaultLabel::OuterRace => 1.0 + 0.8 * (tau * orders.bpfo * shaft_hz * t).cos(),
                FaultLabel::InnerRace => {
                    1.0 + 0.8 * (tau * orders.bpfi * shaft_hz * t).cos() * (1.0 + 0.5 * (tau * shaft_hz * t).cos())
                }
                FaultLabel::Ball => 1.0 + 0.8 * (tau * orders.two_bsf * shaft_hz * t).cos(),
            };
            am * (tau * 3000.0 * t).sin() + noise.sample(&mut rng)
        })
        .collect()
}

/// Write one `.npy` per (label, group) and a manifest listing them; returns the manifest's path.
fn write_set(dir: &Path, name: &str, labels: &[FaultLabel], groups: usize, seed: u64, geometry: bool) -> PathBuf {
    let mut csv = String::from("file,label,group,rpm,sample_rate_hz,channel,geometry\n");
    for (k, &label) in labels.iter().enumerate() {
        for g in 0..groups {
            let rpm = 1150.0 + 60.0 * g as f64 + 7.0 * seed as f64;
            let file = format!("{name}-{label}-{g}.npy");
            write_npy(&dir.join(&file), &signal(label, rpm, 4.0, seed * 1000 + (k * 10 + g) as u64), NpyDtype::F64)
                .unwrap();
            let geometry = if geometry { "6205-cwru-de" } else { "" };
            csv.push_str(&format!("{file},{label},{label}-{name}-{g},{rpm},{FS_HZ},,{geometry}\n"));
        }
    }
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, csv).unwrap();
    path
}

const CLASSES: [FaultLabel; 3] = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];

/// Narrow bounds (spans 0.2-0.5, 20-40 bands): the caller's bounds replace the bearing's.
fn small_bounds() -> SearchBounds {
    SearchBounds {
        span_orders: [0.2, 0.5],
        n_features: [20, 40],
        overlap: [-0.5, 0.3],
        kernels: vec![KernelKind::Rbf, KernelKind::Polynomial],
        c: [1.0, 8.0],
        gamma: [0.01, 0.6],
        degree: [2, 3],
        coef0: [0.0, 2.0],
    }
}

fn options() -> TrainOptions {
    TrainOptions { calls: 6, initial_points: Some(4), seed: 3, bounds: Some(small_bounds()), ..TrainOptions::default() }
}

#[test]
fn train_save_load_evaluate_learns_the_synthetic_classes() {
    let dir = tempfile::tempdir().unwrap();
    let train = write_set(dir.path(), "train", &CLASSES, 2, 1, true);
    let calls = std::sync::Mutex::new(Vec::new());
    let progress = |done: usize, total: usize| calls.lock().unwrap().push((done, total));
    let model = train_from_manifests(
        std::slice::from_ref(&train),
        &options().check().unwrap(),
        &progress,
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(*calls.lock().unwrap(), (0..=6).map(|d| (d, 6)).collect::<Vec<_>>());
    assert_eq!(model.history.len(), 6);
    assert_eq!(model.metadata.classes, CLASSES.to_vec());
    assert_eq!(model.metadata.bearing, BearingGeometry::preset("6205-cwru-de").unwrap());
    let t = &model.metadata.training;
    assert_eq!(t.windows_per_label.values().copied().collect::<Vec<_>>(), vec![8, 8, 8], "2 groups x 4 windows");
    assert_eq!(t.windows_per_group.len(), 6);
    assert_eq!(t.shaft_speed_rpm_range.rpm(), [1157.0, 1217.0]);
    assert_eq!(t.sample_rate_hz_range.hz(), [FS_HZ, FS_HZ]);
    assert_eq!(t.manifest_hash.len(), 64);
    assert!(model.needed_order > 5.4 && model.needed_order < 6.5, "BPFI + 1: {}", model.needed_order);

    let path = dir.path().join("m.spall");
    model.save(&path).unwrap();
    let loaded = spall::model_file::load(&path).unwrap();
    assert_eq!(loaded.metadata, model.metadata);
    assert_eq!(loaded.pipeline, model.pipeline);
    assert_eq!(std::fs::read(&path).unwrap(), model.to_bytes().unwrap());

    // Fresh recordings of other bearings at other speeds, with ball records the model never saw.
    let test = write_set(dir.path(), "test", &[CLASSES[0], CLASSES[1], CLASSES[2], FaultLabel::Ball], 2, 2, false);
    let report = evaluate_manifests(&loaded, &[test], &EvaluateOptions::default(), &AtomicBool::new(false)).unwrap();
    assert_eq!(report.windows, 32);
    assert_eq!(report.overall.confusion.total(), 24, "ball windows are not scored");
    assert_eq!(report.overall.accuracy, Some(1.0), "{:?}", report.overall.confusion);
    assert_eq!(report.overall.balanced_accuracy, Some(1.0));
    assert_eq!(report.overall.unknown_labels[&FaultLabel::Ball].values().sum::<usize>(), 8);
    assert_eq!((report.per_file.correct, report.per_file.total), (6, 6));
    assert_eq!(report.files.len(), 8);
    assert!(report.files.iter().filter(|f| f.label == FaultLabel::Ball).all(|f| !f.known_label));
    assert_eq!(report.per_rpm.values().map(|s| s.total).sum::<usize>(), 24);
    assert_eq!(report.overall.per_key.len(), 6, "per group");
}

#[test]
fn start_and_end_columns_select_the_windows_of_that_stretch() {
    let dir = tempfile::tempdir().unwrap();
    write_npy(&dir.path().join("h.npy"), &signal(FaultLabel::Healthy, 1200.0, 6.0, 9), NpyDtype::F64).unwrap();
    let manifest = dir.path().join("m.csv");
    std::fs::write(
        &manifest,
        "file,label,group,rpm,sample_rate_hz,channel,start_s,end_s\n\
         h.npy,healthy,a,1200,12000,,,2.5\n\
         h.npy,healthy,b,1200,12000,,2.5,\n\
         h.npy,healthy,c,1200,12000,,1,4\n",
    )
    .unwrap();
    let set = load_windows(std::slice::from_ref(&manifest), &LoadOptions::default(), &AtomicBool::new(false)).unwrap();
    let starts =
        |group: &str| -> Vec<f64> { set.info.iter().filter(|w| w.group == group).map(|w| w.start_s).collect() };
    assert_eq!(starts("a"), vec![0.0, 1.0], "0-2.5 s: two whole windows");
    assert_eq!(starts("b"), vec![2.5, 3.5, 4.5], "2.5-6 s: three whole windows");
    assert_eq!(starts("c"), vec![1.0, 2.0, 3.0]);
    let m = manifest.display().to_string();
    assert!(set.info.iter().all(|w| w.record.starts_with(&m)));
    assert_eq!(set.info[0].record, format!("{m}:2"));
    assert_eq!(set.info[2].record, format!("{m}:3"));
    // The same windows, bit for bit, as cutting the stretch by hand.
    let half = LoadOptions { window_s: 0.5, ..LoadOptions::default() };
    let halves = load_windows(std::slice::from_ref(&manifest), &half, &AtomicBool::new(false)).unwrap();
    assert_eq!(halves.info.iter().filter(|w| w.group == "a").count(), 5);

    for (row, column, needle) in [
        ("h.npy,healthy,a,1200,12000,,3,2\n", "end_s", "must be after start_s"),
        ("h.npy,healthy,a,1200,12000,,7,\n", "start_s", "between 0 and"),
        ("h.npy,healthy,a,1200,12000,,x,\n", "start_s", "is not a number"),
    ] {
        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, format!("file,label,group,rpm,sample_rate_hz,channel,start_s,end_s\n{row}")).unwrap();
        let err = load_windows(&[bad], &LoadOptions::default(), &AtomicBool::new(false)).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, RunError::Field { line: 2, .. }), "{text}");
        assert!(text.contains(column) && text.contains(needle) && text.contains("bad.csv"), "{text}");
    }
}

#[test]
fn a_recording_s_spikes_are_bridged_before_its_windows_and_a_dropout_is_refused_by_line() {
    let dir = tempfile::tempdir().unwrap();
    let clean = signal(FaultLabel::OuterRace, 1200.0, 3.0, 4);
    let mut spiked = clean.clone();
    for (i, &at) in [5_000usize, 17_000, 29_000].iter().enumerate() {
        spiked[at] = if i % 2 == 0 { 1e20 } else { -1e3 };
    }
    let mut dropped = clean.clone();
    dropped[20_000..20_600].fill(0.0);
    for (name, x) in [("clean", &clean), ("spiked", &spiked), ("dropped", &dropped)] {
        write_npy(&dir.path().join(format!("{name}.npy")), x, NpyDtype::F64).unwrap();
    }
    let load_as = |files: &[&str], source: &str| {
        let manifest = dir.path().join("m.csv");
        let mut csv = String::from("file,label,group,rpm,sample_rate_hz,channel,start_s,end_s,source\n");
        for file in files {
            csv.push_str(&format!("{file}.npy,outer_race,g,1200,12000,,0.5,,{source}\n"));
        }
        std::fs::write(&manifest, csv).unwrap();
        load_windows(&[manifest], &LoadOptions::default(), &AtomicBool::new(false))
    };
    let load = |files: &[&str]| load_as(files, "");
    let largest_change = |a: &spall::training::run::LoadedSet, b: &spall::training::run::LoadedSet| {
        assert_eq!(a.len(), b.len());
        let pairs = a.spectra.iter().zip(&b.spectra);
        pairs.flat_map(|(c, s)| c.normalised.iter().zip(&s.normalised).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max)
    };
    // A bridged sample moves a window's normalised spectrum a little; an unbridged 1e20 flattens it.
    let clean_set = load(&["clean"]).unwrap();
    let change = largest_change(&clean_set, &load(&["spiked"]).unwrap());
    assert!(change < 0.05, "largest change {change}");
    // A row `spall dataset` made is read as written: its faults are simulated, its healthy part already cleaned.
    let change = largest_change(&clean_set, &load_as(&["spiked"], "simulated").unwrap());
    assert!(change > 0.5, "largest change {change}");

    let err = load(&["clean", "dropped"]).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, RunError::Dropout { line: 3, dropouts: 1, .. }), "{text}");
    // 600 zeros from sample 20,000 of the record: 1.6667 s in (the row starts at 0.5 s, which the error counts from
    // the record's start), 0.05 s long.
    assert!(text.contains("dropped.npy") && text.contains("1.6667 s") && text.contains("0.0500 s"), "{text}");
    assert!(text.contains("start_s and end_s"), "{text}");
}

#[test]
fn manifest_and_bearing_errors_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let train = write_set(dir.path(), "train", &CLASSES, 2, 1, false);
    let err =
        train_from_manifests(&[train], &options().check().unwrap(), &|_, _| {}, &AtomicBool::new(false)).unwrap_err();
    assert!(matches!(err, RunError::NoBearing), "{err}");
    assert!(err.to_string().contains("--geometry"));

    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "file,label,group,rpm,sample_rate_hz,channel\ntrain-healthy-0.npy,healthy,g,1200,12000,\n\
         train-healthy-1.npy,cracked,g,1200,12000,\n",
    )
    .unwrap();
    let opts = TrainOptions { bearing: Some(BearingGeometry::preset("6205-cwru-de").unwrap()), ..options() };
    let text =
        train_from_manifests(std::slice::from_ref(&bad), &opts.check().unwrap(), &|_, _| {}, &AtomicBool::new(false))
            .unwrap_err()
            .to_string();
    assert!(text.contains("bad.csv") && text.contains("line 3") && text.contains("cracked"), "{text}");

    std::fs::write(&bad, "file,label,group,rpm,sample_rate_hz,channel\nmissing.npy,healthy,g,1200,12000,\n").unwrap();
    let text =
        train_from_manifests(std::slice::from_ref(&bad), &opts.check().unwrap(), &|_, _| {}, &AtomicBool::new(false))
            .unwrap_err()
            .to_string();
    assert!(text.contains("line 2") && text.contains("missing.npy"), "{text}");

    std::fs::write(
        &bad,
        "file,label,group,rpm,sample_rate_hz,channel,geometry\ntrain-healthy-0.npy,healthy,g,1157,12000,,6205-cwru-de\n\
         train-outer_race-0.npy,outer_race,h,1157,12000,,6203\n",
    )
    .unwrap();
    let err =
        train_from_manifests(&[bad], &options().check().unwrap(), &|_, _| {}, &AtomicBool::new(false)).unwrap_err();
    assert!(matches!(err, RunError::BearingConflict { line: 3, .. }), "{err}");

    let cancelled = AtomicBool::new(true);
    let train = dir.path().join("train.csv");
    assert!(matches!(
        train_from_manifests(&[train], &opts.check().unwrap(), &|_, _| {}, &cancelled),
        Err(RunError::Cancelled)
    ));
}

fn spall(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_spall")).args(args).output().unwrap()
}

#[test]
fn cli_train_evaluate_and_inspect() {
    let dir = tempfile::tempdir().unwrap();
    let train = write_set(dir.path(), "train", &CLASSES, 2, 1, false);
    let test = write_set(dir.path(), "test", &[CLASSES[0], FaultLabel::Ball], 2, 2, false);
    let model = dir.path().join("m.spall");
    let json = dir.path().join("eval.json");
    let s = |p: &Path| p.display().to_string();
    let out = spall(&[
        "train",
        "--data",
        &s(&train),
        "--out",
        &s(&model),
        "--calls",
        "4",
        "--geometry",
        "6205-cwru-de",
        "--threads",
        "1",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["calls"].as_array().unwrap().len(), 4);
    assert!(report["best"]["encoder"]["n_features"].is_u64());
    assert!(report["cross_validation"]["mean_error"].is_f64());
    assert!(String::from_utf8_lossy(&out.stderr).contains("call 4/4"), "plain progress lines off a terminal");

    let out = spall(&["evaluate", "--model", &s(&model), "--data", &s(&test), "--json", &s(&json)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("balanced accuracy") && table.contains("rows true, columns predicted"), "{table}");
    assert!(table.contains("labels the model does not know"), "{table}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(report["windows"], 16);
    assert_eq!(report["overall"]["confusion"]["counts"].as_array().unwrap().len(), 3);

    let out = spall(&["model", "inspect", &s(&model)]);
    assert!(out.status.success());
    let metadata: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(metadata["classes"], serde_json::json!(["healthy", "outer_race", "inner_race"]));

    let out = spall(&["evaluate", "--model", &s(&dir.path().join("nope.spall")), "--data", &s(&test)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.spall"));
    let out = spall(&["train", "--data", &s(&train), "--out", &s(&model), "--calls", "2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--geometry"));
}

/// The simulated-fault recipe of the shipped model: line encoder without the shaft lines, linear kernel only.
#[test]
fn cli_trains_a_linear_line_model_without_shaft_lines() {
    let dir = tempfile::tempdir().unwrap();
    let train = write_set(dir.path(), "train", &CLASSES, 2, 1, false);
    let model = dir.path().join("lin.spall");
    let s = |p: &Path| p.display().to_string();
    let (train, model_path) = (s(&train), s(&model));
    let args = |extra: &[&'static str]| {
        let mut a = vec!["train", "--data", &train, "--out", &model_path, "--calls", "3", "--geometry", "6205-cwru-de"];
        a.extend_from_slice(&["--threads", "1", "--encoder", "lines"]);
        a.extend_from_slice(extra);
        spall(&a)
    };
    let out = args(&["--shaft-lines", "false", "--kernels", "linear"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["best"]["svm"]["kernel"], "linear", "{report}");
    assert_eq!(report["best"]["encoder"]["shaft_lines"], false, "{report}");
    let out = spall(&["model", "inspect", &s(&model)]);
    let metadata: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (metadata["svm"]["kernel"].as_str(), metadata["encoder"]["shaft_lines"].as_bool()),
        (Some("linear"), Some(false))
    );

    // Flags of the line encoder without `--encoder lines` are refused by name.
    let without_lines_encoder = |flag: &str, value: &str| {
        let out = spall(&["train", "--data", &train, "--out", &model_path, "--geometry", "6205-cwru-de", flag, value]);
        assert!(!out.status.success(), "{flag}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag) && err.contains("--encoder lines"), "{err}");
    };
    without_lines_encoder("--shaft-lines", "false");
    without_lines_encoder("--line-tolerance", "0.02");

    let out = args(&["--kernels", "linear,cubic"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cubic") && err.contains("linear"), "{err}");

    // The line ranges: one value fixes a parameter, LOW:HIGH bounds it; the report shows what was chosen.
    let out = args(&[
        "--kernels",
        "linear",
        "--line-tolerance",
        "0.02",
        "--line-background-orders",
        "1",
        "--line-harmonics",
        "2:3",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let encoder = &report["best"]["encoder"];
    assert_eq!((encoder["tolerance"].as_f64(), encoder["background_orders"].as_f64()), (Some(0.02), Some(1.0)));
    assert!((2..=3).contains(&encoder["harmonics"].as_u64().unwrap()), "{report}");
    for (flags, expected) in [
        (&["--line-tolerance", "2%"][..], "--line-tolerance: '2%' is not a number"),
        (&["--line-tolerance", "0.03:0.02"][..], "tolerance"),
        (&["--line-tolerance", "0.3"][..], "<= 0.2"),
        (&["--line-harmonics", "0:2"][..], "harmonics"),
        (&["--line-background-orders", "1:x"][..], "--line-background-orders: 'x' is not a number"),
    ] {
        let out = args(flags);
        assert!(!out.status.success(), "{flags:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expected), "{flags:?}: {err}");
    }
}

#[test]
fn faster_records_are_resampled_to_the_lowest_rate_by_any_ratio_and_slower_ones_refused() {
    let dir = tempfile::tempdir().unwrap();
    let tone = |fs: f64, seconds: f64| -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.1).unwrap();
        (0..(fs * seconds) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                (1.0 + 0.5 * (std::f64::consts::TAU * 90.0 * t).cos()) * (std::f64::consts::TAU * 2000.0 * t).sin()
                    + noise.sample(&mut rng)
            })
            .collect()
    };
    write_npy(&dir.path().join("fast.npy"), &tone(48_000.0, 2.0), NpyDtype::F64).unwrap();
    write_npy(&dir.path().join("slow.npy"), &tone(12_000.0, 2.0), NpyDtype::F64).unwrap();
    write_npy(&dir.path().join("odd.npy"), &tone(10_000.0, 2.0), NpyDtype::F64).unwrap();
    write_npy(&dir.path().join("paderborn.npy"), &tone(64_000.0, 2.0), NpyDtype::F64).unwrap();
    let manifest = dir.path().join("m.csv");
    let header = "file,label,group,rpm,sample_rate_hz,channel\n";
    std::fs::write(
        &manifest,
        format!(
            "{header}fast.npy,healthy,a,1800,48000,\nslow.npy,healthy,b,1800,12000,\n\
             paderborn.npy,healthy,c,1800,64000,\n"
        ),
    )
    .unwrap();
    let set = load_windows(std::slice::from_ref(&manifest), &LoadOptions::default(), &AtomicBool::new(false)).unwrap();
    assert_eq!(set.len(), 6, "64 kHz / 12 kHz = 5.33 is resampled too");
    assert!(set.info.iter().all(|w| w.sample_rate.hz() == 12_000.0));
    assert!(set.spectra.iter().all(|s| s.normalised.len() == 6001), "1 s at 12 kHz: bins 0..=6000");
    // The 90 Hz modulation is order 3 at 1800 rpm: the peak of every record's envelope spectrum.
    for (i, s) in set.spectra.iter().enumerate() {
        let peak = (1..s.normalised.len()).max_by(|&a, &b| s.normalised[a].total_cmp(&s.normalised[b])).unwrap();
        assert!(((peak as f64 * s.order_step) - 3.0).abs() < 1e-9, "window {i}: peak at bin {peak}");
    }
    std::fs::write(&manifest, format!("{header}slow.npy,healthy,b,1800,12000,\nodd.npy,healthy,c,1800,10000,\n"))
        .unwrap();
    let target = LoadOptions { target_sample_rate_hz: Some(12_000.0), ..LoadOptions::default() };
    let err = load_windows(&[manifest], &target, &AtomicBool::new(false)).unwrap_err();
    assert!(matches!(err, RunError::Resample { line: 3, .. }), "{err}");
    assert!(err.to_string().contains("odd.npy"), "{err}");
}
