//! The healthy baseline and the verdict: a model carrying a baseline fitted on the CWRU healthy record's first
//! half gives every window and record a `baseline` and a `verdict` (library, model file, `spall diagnose` JSON and
//! table, both HTTP routes); a model without one (formats 1-3) gives `"baseline": null`, the label as verdict and a
//! `no_baseline` warning.

mod support;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::{json, Value};
use spall::baseline::{BaselineParams, HealthyRecording, Verdict};
use spall::diagnosis::{diagnose, DiagnoseOptions, WarningCode};
use spall::domain::{FaultLabel, SampleRate, ShaftSpeed};
use spall::model_file::{self, ModelFile};
use support::{f32_body, TestServer};

const FAULTS: [(&str, f64, FaultLabel); 4] = [
    ("12k_Drive_End_IR007_0_105.mat", 1797.0, FaultLabel::InnerRace),
    ("12k_Drive_End_IR014_0_169.mat", 1796.0, FaultLabel::InnerRace),
    ("12k_Drive_End_IR021_0_209.mat", 1797.0, FaultLabel::InnerRace),
    ("12k_Drive_End_OR007@6_0_130.mat", 1796.0, FaultLabel::OuterRace),
];

fn rate() -> SampleRate {
    SampleRate::new(12_000.0).unwrap()
}

/// A fixture cut at 12 kHz (the healthy one, recorded at 48 kHz, resampled as training and diagnosis do).
fn fixture(name: &str) -> Vec<f64> {
    let path = Path::new("tests/fixtures/cwru").join(name);
    let recording = spall::formats::read_recording(&path, &spall::formats::ReadOptions::default()).unwrap();
    let from = recording
        .sample_rate
        .unwrap_or(SampleRate::new(if name.starts_with("normal") { 48_000.0 } else { 12_000.0 }).unwrap());
    if spall::dsp::is_faster(from, rate()) {
        spall::dsp::resample(&recording.samples, from, rate()).unwrap()
    } else {
        recording.samples
    }
}

/// A model trained without a baseline (the single-member format-3 fixture) with a baseline fitted on the healthy
/// cut's first 2 s, written in the current format and read back.
fn model_with_baseline() -> (ModelFile, Vec<u8>) {
    let shipped = model_file::load(Path::new(FORMAT3_MODEL)).unwrap();
    let healthy = fixture("normal_0_97.mat");
    let recording = HealthyRecording {
        name: "normal_0_97 0-2 s",
        samples: &healthy[..24_000],
        sample_rate: rate(),
        shaft: ShaftSpeed::from_rpm(1796.0).unwrap(),
    };
    let baseline = BaselineParams::default().check().unwrap().fit(&[recording]).unwrap();
    let metadata = shipped.metadata.with_baseline(baseline);
    let bytes = model_file::to_bytes(&metadata, &shipped.pipeline).unwrap();
    (model_file::from_bytes(&bytes).unwrap(), bytes)
}

/// A model file of format 3: one member, no baseline.
const FORMAT3_MODEL: &str = "tests/fixtures/models/default-format3-125c952.spall";

fn options(window_s: Option<f64>) -> DiagnoseOptions {
    DiagnoseOptions { window_s, ..DiagnoseOptions::default() }
}

#[test]
fn old_models_give_no_baseline_the_label_as_verdict_and_a_warning() {
    let samples = fixture("12k_Drive_End_OR007@6_0_130.mat");
    let shaft = ShaftSpeed::from_rpm(1796.0).unwrap();
    for path in ["tests/fixtures/models/default-format2-0b6d0ed.spall", FORMAT3_MODEL] {
        let model = model_file::load(Path::new(path)).unwrap();
        assert!(model.metadata.baseline.is_none(), "{path}");
        let answer = diagnose(&model, &samples, rate(), shaft, options(None)).unwrap();
        assert_eq!(answer.verdict, Verdict::Class(answer.label), "{path}");
        assert!(answer.windows.iter().all(|w| w.verdict == Verdict::Class(w.label) && w.baseline.is_none()));
        let warning = answer.warnings.iter().find(|w| w.code == WarningCode::NoBaseline).expect("no_baseline warning");
        assert!(warning.message.contains("no healthy baseline"), "{}", warning.message);
        let json = serde_json::to_value(&answer).unwrap();
        assert_eq!(json["baseline"], Value::Null);
        assert_eq!(json["verdict"], answer.label.as_str());
        assert_eq!(json["windows"][0]["baseline"], Value::Null);
    }
}

#[test]
fn the_baseline_round_trips_in_format_4_and_a_broken_one_is_refused() {
    let (model, bytes) = model_with_baseline();
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 4);
    let baseline = model.metadata.baseline.as_ref().unwrap();
    assert_eq!(baseline.frames, 16);
    assert_eq!(baseline.shape.len(), 8);
    assert!(baseline.threshold > 1.0 && baseline.threshold < 5.0, "{baseline:?}");
    let mut broken = model.metadata.clone();
    broken.baseline.as_mut().unwrap().threshold = -1.0;
    let err = model_file::to_bytes(&broken, &model.pipeline).unwrap_err();
    assert!(err.to_string().contains("threshold"), "{err}");
}

#[test]
fn real_faults_leave_the_baseline_and_the_held_out_healthy_half_does_not() {
    let (model, _) = model_with_baseline();
    for (name, rpm, _) in FAULTS {
        let samples = fixture(name);
        let answer = diagnose(&model, &samples, rate(), ShaftSpeed::from_rpm(rpm).unwrap(), options(None)).unwrap();
        let record = answer.baseline.as_ref().unwrap();
        assert!(record.abnormal && record.deviation > record.threshold, "{name}: {record:?}");
        assert!(!answer.verdict.is_healthy(), "{name}: {answer:?}");
        for w in &answer.windows {
            assert!(w.baseline.as_ref().unwrap().abnormal, "{name} window {}: {:?}", w.index, w.baseline);
            assert!(!w.verdict.is_healthy(), "{name} window {}", w.index);
        }
        assert!(answer.warnings.iter().all(|w| w.code != WarningCode::NoBaseline), "{:?}", answer.warnings);
    }
    let healthy = fixture("normal_0_97.mat");
    let shaft = ShaftSpeed::from_rpm(1796.0).unwrap();
    let answer = diagnose(&model, &healthy[24_000..], rate(), shaft, options(Some(0.125))).unwrap();
    assert_eq!(answer.windows.len(), 16);
    let alarms = answer.windows.iter().filter(|w| !w.verdict.is_healthy()).count();
    assert_eq!(alarms, 0, "{:?}", answer.windows);
    assert_eq!(answer.verdict, Verdict::Class(FaultLabel::Healthy));
    let record = answer.baseline.as_ref().unwrap();
    assert_eq!(record.frames, 16);
    assert!(!record.abnormal, "{record:?}");
}

#[test]
fn a_speed_outside_the_healthy_recordings_is_warned_about() {
    let (model, _) = model_with_baseline();
    let samples = fixture("12k_Drive_End_IR007_0_105.mat");
    let answer = diagnose(&model, &samples, rate(), ShaftSpeed::from_rpm(1200.0).unwrap(), options(None)).unwrap();
    assert!(answer.warnings.iter().any(|w| w.code == WarningCode::SpeedOutsideBaseline), "{:?}", answer.warnings);
}

#[test]
fn the_json_answer_carries_baseline_and_verdict() {
    let (model, _) = model_with_baseline();
    let samples = fixture("12k_Drive_End_IR007_0_105.mat");
    let answer = diagnose(&model, &samples, rate(), ShaftSpeed::from_rpm(1797.0).unwrap(), options(None)).unwrap();
    let json = serde_json::to_value(&answer).unwrap();
    for (what, value) in [("record", &json), ("window", &json["windows"][0])] {
        let b = &value["baseline"];
        for key in ["deviation", "threshold", "level_deviation", "level_threshold", "frames"] {
            assert!(b[key].is_number(), "{what}: {key} in {b}");
        }
        assert!(b["abnormal"].is_boolean() && b["level_abnormal"].is_boolean(), "{what}: {b}");
        assert_eq!(b["top_features"].as_array().unwrap().len(), 3, "{what}: {b}");
        assert!(b["top_features"][0]["feature"].is_string(), "{what}: {b}");
        let verdict = value["verdict"].as_str().unwrap();
        assert!(verdict == "abnormal" || verdict.parse::<FaultLabel>().is_ok(), "{what}: {verdict}");
    }
}

#[test]
fn spall_diagnose_prints_the_verdict_in_its_table_and_json() {
    let (_, bytes) = model_with_baseline();
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("m.spall");
    std::fs::write(&model, bytes).unwrap();
    let record = "tests/fixtures/cwru/12k_Drive_End_IR007_0_105.mat";
    let run = |extra: &[&str]| {
        let mut args = vec!["diagnose", "--model", model.to_str().unwrap(), record, "--sample-rate-hz", "12000"];
        args.extend_from_slice(&["--rpm", "1797"]);
        args.extend_from_slice(extra);
        let out = Command::new(env!("CARGO_BIN_EXE_spall")).args(&args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let table = run(&[]);
    let header = table.lines().next().unwrap();
    assert!(header.contains("verdict") && header.contains("deviation"), "{table}");
    let row = table.lines().nth(1).unwrap();
    let columns: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(columns[1], "inner_race", "{table}");
    assert_eq!(columns[2], "inner_race", "{table}");
    let json: Value = serde_json::from_str(&run(&["--json"])).unwrap();
    assert_eq!(json[0]["diagnosis"]["verdict"], "inner_race", "{json}");
    assert_eq!(json[0]["diagnosis"]["baseline"]["abnormal"], true, "{json}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn both_http_routes_answer_with_baseline_and_verdict() {
    let (_, bytes) = model_with_baseline();
    let server = TestServer::start(Some(&bytes), None, &[]).await;
    let client = reqwest::Client::builder().timeout(Duration::from_secs(60)).build().unwrap();
    let samples = fixture("12k_Drive_End_OR007@6_0_130.mat");
    let body = json!({"sample_rate_hz": 12_000.0, "shaft_speed_rpm": 1796.0, "acceleration": samples});
    let response = client.post(server.url("/v1/diagnose")).json(&body).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["verdict"], "outer_race", "{answer}");
    assert_eq!(answer["baseline"]["abnormal"], true, "{answer}");
    assert!(answer["windows"][0]["verdict"].is_string(), "{answer}");

    let url = server.url("/v1/diagnose?sample_rate_hz=12000&shaft_speed_rpm=1796");
    let binary = client.post(url).header("content-type", "application/octet-stream").body(f32_body(&samples));
    let answer: Value = binary.send().await.unwrap().json().await.unwrap();
    assert_eq!(answer["verdict"], "outer_race", "{answer}");
    assert!(answer["baseline"]["deviation"].as_f64().unwrap() > answer["baseline"]["threshold"].as_f64().unwrap());

    let file = std::fs::read("tests/fixtures/cwru/12k_Drive_End_IR014_0_169.mat").unwrap();
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", "12000")
        .part("file", reqwest::multipart::Part::bytes(file).file_name("ir.mat"));
    let response = client.post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let answer: Value = response.json().await.unwrap();
    let text = answer.to_string();
    assert!(text.contains("\"verdict\":\"inner_race\"") && text.contains("\"deviation\""), "{answer}");
    server.stop().await;
}

#[test]
fn openapi_documents_baseline_and_verdict() {
    let text = std::fs::read_to_string("openapi.yaml").unwrap();
    for needle in [
        "    BaselineScore:",
        "    Verdict:",
        "required: [index, start_s, label, scores, baseline, verdict, agreement]",
    ] {
        assert!(text.contains(needle), "openapi.yaml lacks {needle}");
    }
    let diagnosis = text.split("    Diagnosis:").nth(1).unwrap();
    assert!(diagnosis.contains("verdict: { $ref: '#/components/schemas/Verdict' }"));
}
