//! `spall commission` and `commission::run` on the CWRU fixture cut of the healthy record (4 s at 48 kHz), then the
//! commissioned model on the real fault cuts; and bad inputs, each refused with the file and field named.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::AtomicBool;

use spall::commission::{self, CommissionError, CommissionParams, HealthyRecording};
use spall::diagnosis::{diagnose, DiagnoseOptions};
use spall::domain::{FaultLabel, SampleRate, ShaftSpeed};
use spall::formats::{read_recording, ReadOptions};
use spall::machine::{Machine, MachineParams};

const MACHINE: &str = r#"
id = "cwru-de"
bearing = "6205-cwru-de"
speeds_rpm = [1797, 1772, 1750, 1730]
sample_rate_hz = 12000
"#;

const HEALTHY_ROW: &str = "normal_0_97.mat,healthy,normal,1796,48000,X097_DE_time";

/// The fault cuts beside the healthy one, with their channel and label.
const FAULT_CUTS: [(&str, &str, FaultLabel); 4] = [
    ("12k_Drive_End_IR007_0_105.mat", "X105_DE_time", FaultLabel::InnerRace),
    ("12k_Drive_End_IR014_0_169.mat", "X169_DE_time", FaultLabel::InnerRace),
    ("12k_Drive_End_IR021_0_209.mat", "X209_DE_time", FaultLabel::InnerRace),
    ("12k_Drive_End_OR007@6_0_130.mat", "X130_DE_time", FaultLabel::OuterRace),
];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cwru")
}

fn spall(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spall")).args(args).output().expect("the spall binary runs")
}

fn machine(text: &str) -> Machine {
    MachineParams::from_toml("machine.toml", text).unwrap().check().unwrap()
}

/// A folder with the machine description and a healthy manifest naming the fixture by a path relative to it.
fn inputs(dir: &Path, machine: &str, healthy_rows: &[&str]) -> (PathBuf, PathBuf) {
    std::fs::copy(fixtures().join("normal_0_97.mat"), dir.join("normal_0_97.mat")).unwrap();
    let machine_path = dir.join("machine.toml");
    std::fs::write(&machine_path, machine).unwrap();
    let healthy_path = dir.join("healthy.csv");
    let mut csv = String::from("file,label,group,rpm,sample_rate_hz,channel,start_s,end_s\n");
    for row in healthy_rows {
        csv.push_str(row);
        csv.push('\n');
    }
    std::fs::write(&healthy_path, csv).unwrap();
    (machine_path, healthy_path)
}

/// Small enough to be quick, large enough that the recipe finds the fault lines.
const QUICK: [&str; 6] = ["--calls", "8", "--samples-per-configuration", "1", "--threads", "2"];

fn assert_diagnoses_the_fault_cuts(model_path: &Path) {
    let model = spall::model_file::load(model_path).unwrap();
    for (file, channel, label) in FAULT_CUTS {
        let recording = read_recording(&fixtures().join(file), &ReadOptions::with_channel(channel)).unwrap();
        let rate = SampleRate::new(12_000.0).unwrap();
        let shaft = recording.shaft_speed.unwrap_or(ShaftSpeed::from_rpm(1797.0).unwrap());
        let options = DiagnoseOptions::default();
        let diagnosis = diagnose(&model, &recording.samples, rate, shaft, options).unwrap();
        assert_eq!(diagnosis.label, label, "{file}: {:?}", diagnosis.scores);
    }
}

#[test]
fn commission_on_the_healthy_cut_diagnoses_the_real_fault_cuts() {
    let dir = tempfile::tempdir().unwrap();
    let (machine_path, healthy_path) = inputs(dir.path(), MACHINE, &[&format!("{HEALTHY_ROW},,")]);
    let model_path = dir.path().join("model.spall");
    let report_path = dir.path().join("report.json");
    let mut args = vec![
        "commission",
        "--machine",
        machine_path.to_str().unwrap(),
        "--healthy",
        healthy_path.to_str().unwrap(),
        "--out",
        model_path.to_str().unwrap(),
        "--report",
        report_path.to_str().unwrap(),
    ];
    args.extend(QUICK);
    let output = spall(&args);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("inner CV error") && stdout.contains("healthy-label false alarms"), "{stdout}");

    let report_text = std::fs::read_to_string(&report_path).unwrap();
    assert!(!report_text.contains(dir.path().to_str().unwrap()), "the report names no absolute path");
    let report: serde_json::Value = serde_json::from_str(&report_text).unwrap();
    assert_eq!(report["chosen"]["sample_rate_hz"], 12_000.0);
    assert_eq!(report["chosen"]["members"], 3, "three members by default");
    let members = report["cross_validation"]["member_mean_errors"].as_array().unwrap();
    assert_eq!(members.len(), 3, "{report}");
    assert_eq!(members[0], report["cross_validation"]["mean_error"], "the first member's is the model's");
    assert!(stdout.contains("members' inner CV errors"), "{stdout}");
    // 4 s: 2.8 s train, 1.2 s held out: one 1 s window, too few for a rate, and the report says so.
    assert_eq!(report["healthy_label_false_alarms"]["windows"], 1);
    let codes: Vec<&str> = report["warnings"].as_array().unwrap().iter().map(|w| w["code"].as_str().unwrap()).collect();
    assert!(codes.contains(&"too_little_healthy_data"), "{codes:?}");
    assert!(!codes.contains(&"speed_outside_healthy"), "1730-1797 rpm are within 5 % of 1796: {codes:?}");
    let phases: Vec<&str> =
        report["phases_s"].as_array().unwrap().iter().map(|p| p["phase"].as_str().unwrap()).collect();
    assert_eq!(phases, ["read_healthy", "generate", "train", "validate"]);
    for row in report["held_out_simulated_recall"].as_array().unwrap() {
        assert!(row["windows"].as_u64().unwrap() > 0, "{row}");
    }
    let lines = report["line_to_background"].as_array().unwrap();
    assert_eq!(lines.len(), 2, "one per fault class: {lines:?}");

    let model = spall::model_file::load(&model_path).unwrap();
    let ensemble = model.metadata.ensemble.as_ref().expect("an ensemble lists its members");
    let hashes: std::collections::BTreeSet<&str> = ensemble.members.iter().map(|m| m.manifest_hash.as_str()).collect();
    assert_eq!((model.other_members.len(), hashes.len()), (2, 3), "three members, each on its own draw");
    let record = model.metadata.commission.as_ref().expect("the model records its commissioning");
    assert_eq!(record.machine.id, "cwru-de");
    assert_eq!(record.report, report);
    let inspected = spall(&["model", "inspect", model_path.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&inspected.stdout).contains("held_out_simulated_recall"));
    assert_diagnoses_the_fault_cuts(&model_path);
}

#[test]
fn the_library_call_commissions_and_reports_progress() {
    let machine = machine(MACHINE);
    let healthy = [HealthyRecording {
        path: fixtures().join("normal_0_97.mat"),
        channel: Some("X097_DE_time".into()),
        rpm: 1796.0,
        sample_rate_hz: Some(48_000.0),
        start_s: None,
        end_s: None,
    }];
    let work = tempfile::tempdir().unwrap();
    let params = CommissionParams {
        calls: 8,
        samples_per_configuration: 1,
        threads: 2,
        members: 1,
        work_dir: Some(work.path().to_path_buf()),
        ..CommissionParams::default()
    }
    .check()
    .unwrap();
    let phases = std::sync::Mutex::new(Vec::new());
    let progress = |p: commission::Progress| {
        let mut phases = phases.lock().unwrap();
        if phases.last() != Some(&p.phase) {
            phases.push(p.phase);
        }
    };
    let done = commission::run(&machine, &healthy, &params, &progress, &AtomicBool::new(false)).unwrap();
    assert_eq!(phases.into_inner().unwrap().len(), 3, "generate, train and validate report progress");
    assert!(work.path().join("train-1/manifest.csv").is_file(), "a given work folder keeps the sets");
    assert!(!work.path().join("train-2").exists(), "one member, one draw");
    let path = work.path().join("model.spall");
    std::fs::write(&path, &done.model_bytes).unwrap();
    assert_eq!(done.report.machine_id, "cwru-de");
    let cv = &done.report.cross_validation;
    assert_eq!(cv.member_mean_errors, vec![cv.mean_error], "one member, its own error");
    assert_diagnoses_the_fault_cuts(&path);

    let cancelled = commission::run(&machine, &healthy, &params, &|_| {}, &AtomicBool::new(true));
    assert!(matches!(cancelled, Err(CommissionError::Cancelled)), "{cancelled:?}");
}

/// Runs `spall commission` on bad inputs; the error names the file and the field.
fn refused(machine: &str, rows: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let (machine_path, healthy_path) = inputs(dir.path(), machine, rows);
    let out = dir.path().join("model.spall");
    let output = spall(&[
        "commission",
        "--machine",
        machine_path.to_str().unwrap(),
        "--healthy",
        healthy_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(!out.exists(), "no model is written");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn bad_inputs_name_the_file_and_field() {
    let healthy = format!("{HEALTHY_ROW},,");
    let unknown_bearing = refused(&MACHINE.replace("6205-cwru-de", "9,7.94"), &[&healthy]);
    assert!(unknown_bearing.contains("machine.toml") && unknown_bearing.contains("bearing"), "{unknown_bearing}");
    let no_speeds = refused(&MACHINE.replace("speeds_rpm = [1797, 1772, 1750, 1730]", ""), &[&healthy]);
    assert!(no_speeds.contains("machine.toml") && no_speeds.contains("speeds_rpm"), "{no_speeds}");
    let missing = refused(MACHINE, &["missing.mat,healthy,normal,1796,48000,X097_DE_time,,"]);
    assert!(missing.contains("missing.mat") && missing.contains("'file'"), "{missing}");
    let slow = refused(MACHINE, &["normal_0_97.mat,healthy,normal,1796,200,X097_DE_time,,"]);
    assert!(slow.contains("normal_0_97.mat") && slow.contains("'sample_rate_hz'"), "{slow}");
    let short = refused(MACHINE, &[&format!("{HEALTHY_ROW},0,1.5")]);
    assert!(short.contains("normal_0_97.mat") && short.contains("'end_s'"), "{short}");
    let faulty = refused(MACHINE, &["normal_0_97.mat,inner_race,normal,1796,48000,X097_DE_time,,"]);
    assert!(faulty.contains("healthy.csv") && faulty.contains("'label'"), "{faulty}");
}
