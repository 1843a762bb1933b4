//! The `spall` binary as a plant engineer runs it: results on stdout, errors on stderr with a non-zero exit.

use std::process::{Command, Output};

fn spall(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spall")).args(args).output().expect("the spall binary runs")
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The first 2 s (24,000 samples at 12 kHz) of the CWRU record, cut by `tests/fixtures/make_cuts.py`.
const CWRU_IR: &str = "tests/fixtures/cwru/12k_Drive_End_IR007_0_105.mat";

#[test]
fn bearing_prints_the_characteristic_frequencies() {
    let out = spall(&["bearing", "6205-cwru-de", "--rpm", "1797"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((report["orders"]["bpfi"].as_f64().unwrap() - 5.4152).abs() < 1e-3);
    assert!((report["frequencies_hz"]["bpfo"].as_f64().unwrap() - 3.5848 * 29.95).abs() < 0.05);
    let custom = spall(&["bearing", "9,7.94,39.04", "--rpm", "1797"]);
    assert!(custom.status.success(), "{}", stderr(&custom));
    let bad = spall(&["bearing", "9,7.94", "--rpm", "1797"]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("Z,ball_mm,pitch_mm"), "{}", stderr(&bad));
}

#[test]
fn envelope_writes_csv_and_features_print_json() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("env.csv");
    let out = spall(&["envelope", CWRU_IR, "--sample-rate-hz", "12000", "--out", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frequency_hz,order,amplitude,normalised_amplitude"));
    assert_eq!(lines.count(), 12_001, "24,000 samples give 12,001 one-sided bins");

    let auto = spall(&["envelope", CWRU_IR, "--sample-rate-hz", "12000", "--band", "auto"]);
    assert!(auto.status.success(), "{}", stderr(&auto));
    assert!(stderr(&auto).contains("demodulation band: centre"), "{}", stderr(&auto));

    let features = spall(&[
        "features",
        CWRU_IR,
        "--sample-rate-hz",
        "12000",
        "--span",
        "0.44",
        "--n-features",
        "100",
        "--overlap",
        "0",
    ]);
    assert!(features.status.success(), "{}", stderr(&features));
    let value: serde_json::Value = serde_json::from_slice(&features.stdout).unwrap();
    assert_eq!(value["features"].as_array().unwrap().len(), 100);
    assert_eq!(value["centre_orders"].as_array().unwrap().len(), 100);
}

#[test]
fn input_errors_name_what_is_missing() {
    let no_rate = spall(&["envelope", CWRU_IR]);
    assert!(!no_rate.status.success());
    assert!(stderr(&no_rate).contains("--sample-rate-hz"), "{}", stderr(&no_rate));
    let missing = spall(&["envelope", "no/such/file.mat", "--sample-rate-hz", "12000"]);
    assert!(!missing.status.success());
    assert!(stderr(&missing).contains("no/such/file.mat"), "{}", stderr(&missing));
    let channel = spall(&["envelope", CWRU_IR, "--sample-rate-hz", "12000", "--channel", "X999_DE_time"]);
    assert!(!channel.status.success());
    assert!(stderr(&channel).contains("X105_DE_time"), "the error lists the real channels: {}", stderr(&channel));
    let past_nyquist = spall(&[
        "features",
        CWRU_IR,
        "--sample-rate-hz",
        "12000",
        "--span",
        "1.0",
        "--n-features",
        "500",
        "--overlap",
        "0",
    ]);
    assert!(!past_nyquist.status.success());
    assert!(stderr(&past_nyquist).contains("only reaches order"), "{}", stderr(&past_nyquist));
    let band = spall(&["envelope", CWRU_IR, "--sample-rate-hz", "12000", "--band", "7000:9000"]);
    assert!(!band.status.success(), "a band above Nyquist is refused");
}

#[test]
fn simulate_writes_a_record_and_reports_the_effective_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("outer.npy");
    let out = spall(&[
        "simulate",
        "--fault",
        "outer",
        "--condition",
        "0",
        "--span-deg",
        "1.8",
        "--depth-m",
        "0.001",
        "--duration-s",
        "0.2",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let spall_report = &report["effective"]["spalls"][0];
    // 1 mm is far beyond the geometric maximum: the depth is capped to it and says so.
    let depth = spall_report["depth_m"].as_f64().unwrap();
    let max = spall_report["max_depth_m"].as_f64().unwrap();
    assert!(depth == max && depth < 1e-3, "{spall_report}");
    assert!((report["effective"]["characteristic_hz"]["bpfo"].as_f64().unwrap() - 76.4).abs() < 0.1);
    let recording = spall::formats::read_recording(&out_file, &Default::default()).unwrap();
    assert_eq!(recording.samples.len(), 12_800);

    let bad = spall(&["simulate", "--fault", "outer", "--condition", "7", "--out", out_file.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("--condition 7"), "{}", stderr(&bad));
    let bad_span = spall(&["simulate", "--fault", "inner", "--span-deg", "400", "--out", out_file.to_str().unwrap()]);
    assert!(!bad_span.status.success());
    assert!(stderr(&bad_span).contains("span"), "{}", stderr(&bad_span));
}

/// With 10 um of clearance, a 300 N load shared with the housing's support leaves no ball loaded; sent through the
/// bearing it loads a zone and the bearing carries all of it.
#[test]
fn simulate_takes_clearance_and_the_static_load_path() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("outer.npy");
    let run = |extra: &[&str]| {
        let mut args = vec!["simulate", "--fault", "outer", "--rpm", "1797", "--load-n", "300", "--geometry"];
        args.extend_from_slice(&["6205-cwru-de", "--radial-clearance-m", "1e-5", "--duration-s", "0.1"]);
        args.extend_from_slice(&["--sample-rate-hz", "12000", "--out", out_file.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let out = spall(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_str::<serde_json::Value>(&stdout(&out)).unwrap()["effective"].clone()
    };
    let shared = run(&[]);
    assert_eq!(shared["loaded_balls"], 0, "{shared}");
    assert_eq!(shared["radial_clearance_m"].as_f64(), Some(1e-5));
    let through = run(&["--load-through-bearing"]);
    assert!(through["loaded_balls"].as_u64().unwrap() > 0, "{through}");
    assert!((through["bearing_load_n"].as_f64().unwrap() - 300.0).abs() < 1.0, "{through}");
}

#[test]
fn dataset_errors_name_the_preset_or_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = spall(&["dataset", "--preset", "nope", "--out", dir.path().to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("thesis-table6"), "{}", stderr(&out));
    let spec = dir.path().join("bad.toml");
    std::fs::write(&spec, "name = \"x\"\nseed = 1\nbogus = 2\n").unwrap();
    let out = spall(&["dataset", "--spec", spec.to_str().unwrap(), "--out", dir.path().join("o").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("bogus"), "{}", stderr(&out));
    let bad_shard = spall(&["dataset", "--preset", "cwru-de", "--shard", "3/3", "--out", dir.path().to_str().unwrap()]);
    assert!(!bad_shard.status.success());
    assert!(stderr(&bad_shard).contains("3/3"), "{}", stderr(&bad_shard));
    // The cwru-de preset mixes in a real healthy recording, which is the caller's to give.
    let no_healthy = spall(&["dataset", "--preset", "cwru-de", "--out", dir.path().join("c").to_str().unwrap()]);
    assert!(!no_healthy.status.success());
    let text = stderr(&no_healthy);
    assert!(text.contains("--healthy FILE:CHANNEL") && text.contains("normal_0_97.mat:X097_DE_time"), "{text}");
    assert!(!dir.path().join("c").join("manifest.csv").exists());
}

/// A healthy-only spec whose source is not on disk: `--healthy` gives the recording.
const HEALTHY_ONLY_SPEC: &str = r#"
name = "healthy-only"
seed = 1
bearing = "6205-cwru-de"
contact = { law = "dry_hertz", damping_n_s_per_m = 20.0 }
duration_s = 0.5
sample_rate_hz = 12000.0
samples_per_configuration = 1

[[healthy]]
file = "not/here/normal_0_97.mat"
channel = "X097_DE_time"
sample_rate_hz = 48000.0
rpm = 1796.0
part = "second_half"

[[groups]]
name = "h"
faults = []
speeds_rpm = []
static_loads_n = []
spans_deg = []
depth_ratios = []
snr_db = 30.0
healthy_samples = 3
"#;

/// `--healthy FILE:CHANNEL` replaces the spec's recording and keeps what the file does not state: the rate of a CWRU
/// file and the part of the record the spec uses. The path, given from the working folder, is made absolute for a
/// spec read from its own folder.
#[test]
fn dataset_healthy_gives_the_recording_and_keeps_the_specs_part_and_rate() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("healthy-only.toml");
    std::fs::write(&spec, HEALTHY_ONLY_SPEC).unwrap();
    let set = dir.path().join("set");
    let healthy = "tests/fixtures/cwru/normal_0_97.mat:X097_DE_time";
    let args = ["dataset", "--spec", spec.to_str().unwrap(), "--out", set.to_str().unwrap(), "--healthy", healthy];
    let out = spall(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let written = std::fs::read_to_string(set.join("spec.toml")).unwrap();
    let source = spall::dataset::DatasetSpec::from_toml("spec.toml", &written).unwrap().healthy;
    assert_eq!(source.len(), 1, "{written}");
    let fixture = std::env::current_dir().unwrap().join("tests/fixtures/cwru/normal_0_97.mat");
    assert_eq!(source[0].file, fixture);
    assert_eq!(source[0].channel.as_deref(), Some("X097_DE_time"));
    assert_eq!((source[0].sample_rate_hz, source[0].rpm), (Some(48_000.0), 1796.0));
    assert_eq!(source[0].part, spall::dataset::RecordPart::SecondHalf);
    let manifest = spall::formats::manifest::Manifest::load(&set.join("manifest.csv")).unwrap();
    assert_eq!(manifest.entries.len(), 3);
    for entry in &manifest.entries {
        assert_eq!(entry.metadata_value("healthy_file"), Some(fixture.to_str().unwrap()));
    }
}
