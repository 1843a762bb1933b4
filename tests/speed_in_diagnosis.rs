//! The shaft speed inside a diagnosis, with the shipped model, over HTTP (port 0) and the CLI: estimated when none
//! is sent, checked when one is (`speed_mismatch`), watched over the record's windows (`speed_varies`), and a 422
//! naming the field when the record shows no confident speed.

mod support;

use std::f64::consts::TAU;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde_json::{json, Value};
use support::TestServer;

const FS_HZ: f64 = 12_000.0;
/// The speed the IR007 record's file states.
const IR007_RPM: f64 = 1797.0;
const IR007: &str = "tests/fixtures/cwru/12k_Drive_End_IR007_0_105.mat";

fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(120)).build().unwrap()
}

/// The IR007 cut's drive-end channel, without the speed its file states.
fn ir007() -> Vec<f64> {
    let opts = spall::formats::ReadOptions::with_channel("X105_DE_time");
    spall::formats::read_recording(Path::new(IR007), &opts).unwrap().samples
}

/// White Gaussian noise, seeded.
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    (0..n).map(|_| normal.sample(&mut rng)).collect()
}

/// Two seconds of shaft harmonics 1-12 in noise whose speed steps from `first_rpm` to `second_rpm` halfway.
fn stepped_speed(first_rpm: f64, second_rpm: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phases: Vec<f64> = (0..12).map(|_| rng.random_range(0.0..TAU)).collect();
    let n = (2.0 * FS_HZ) as usize;
    let mut x = noise(n, seed + 1).into_iter().map(|v| 0.2 * v).collect::<Vec<f64>>();
    for (i, v) in x.iter_mut().enumerate() {
        let t = i as f64 / FS_HZ;
        let shaft_hz = if i < n / 2 { first_rpm } else { second_rpm } / 60.0;
        *v += phases
            .iter()
            .enumerate()
            .map(|(k, phase)| {
                let h = (k + 1) as f64;
                (TAU * h * shaft_hz * t + phase).sin() / h.sqrt()
            })
            .sum::<f64>();
    }
    x
}

async fn diagnose(c: &reqwest::Client, server: &TestServer, body: &Value) -> (u16, Value) {
    let response = c.post(server.url("/v1/diagnose")).json(body).send().await.unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap())
}

fn codes(answer: &Value) -> Vec<String> {
    answer["warnings"].as_array().unwrap().iter().map(|w| w["code"].as_str().unwrap().to_string()).collect()
}

fn warning<'a>(answer: &'a Value, code: &str) -> Option<&'a str> {
    answer["warnings"].as_array().unwrap().iter().find(|w| w["code"] == code).and_then(|w| w["message"].as_str())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_service_estimates_checks_and_watches_the_shaft_speed() {
    let model = std::fs::read("models/default.spall").unwrap();
    let server = TestServer::start(Some(&model), None, &[]).await;
    let c = client();
    let record = ir007();

    // Estimated: no speed sent.
    let (status, answer) = diagnose(&c, &server, &json!({"sample_rate_hz": FS_HZ, "acceleration": record})).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("inner_race")), "{answer}");
    assert_eq!(answer["speed"]["source"], "estimated", "{answer}");
    let rpm = answer["speed"]["rpm"].as_f64().unwrap();
    assert!((rpm - IR007_RPM).abs() / IR007_RPM < 0.005, "{rpm} rpm: {answer}");
    assert_eq!(answer["speed"]["estimate_rpm"].as_f64(), Some(rpm), "{answer}");
    assert_eq!(answer["shaft_speed_rpm"].as_f64(), Some(rpm), "{answer}");

    // Given, and right: the estimate beside it, no mismatch.
    let body = json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": IR007_RPM, "acceleration": record});
    let (status, answer) = diagnose(&c, &server, &body).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("inner_race")), "{answer}");
    assert_eq!(answer["speed"]["source"], "given", "{answer}");
    assert_eq!(answer["speed"]["rpm"].as_f64(), Some(IR007_RPM), "{answer}");
    assert!((answer["speed"]["estimate_rpm"].as_f64().unwrap() - rpm).abs() < 1e-9, "{answer}");
    assert!(!codes(&answer).iter().any(|c| c.starts_with("speed_")), "{answer}");

    // Given 5 % too fast: the speed used is the caller's, with a warning saying by how much.
    let body = json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": IR007_RPM * 1.05, "acceleration": record});
    let (status, answer) = diagnose(&c, &server, &body).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["speed"]["source"], "given", "{answer}");
    let message = warning(&answer, "speed_mismatch").unwrap_or_else(|| panic!("no speed_mismatch: {answer}"));
    let model = spall::model_file::load(std::path::Path::new("models/default.spall")).unwrap();
    let (tolerance, _) = spall::diagnosis::speed_tolerance(&model);
    let stated = format!("line tolerance ({:.2} %)", 100.0 * tolerance);
    assert!(message.contains("-4.") && message.contains(&stated), "{message} lacks {stated}");

    // A speed that steps by 5 % halfway through a two-window record.
    let stepped = stepped_speed(IR007_RPM, IR007_RPM * 1.05, 7);
    let body = json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": IR007_RPM, "acceleration": stepped});
    let (status, answer) = diagnose(&c, &server, &body).await;
    assert_eq!(status, 200, "{answer}");
    assert!(warning(&answer, "speed_varies").is_some(), "{answer}");
    // The same record at one speed does not vary.
    let steady = stepped_speed(IR007_RPM, IR007_RPM, 7);
    let body = json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": IR007_RPM, "acceleration": steady});
    let (status, answer) = diagnose(&c, &server, &body).await;
    assert_eq!(status, 200, "{answer}");
    assert!(!codes(&answer).iter().any(|c| c.starts_with("speed_")), "{answer}");

    // Noise alone shows no speed: a 422 on the field, saying why.
    let (status, answer) =
        diagnose(&c, &server, &json!({"sample_rate_hz": FS_HZ, "acceleration": noise(24_000, 3)})).await;
    assert_eq!(status, 422, "{answer}");
    assert_eq!(answer["error"]["field"], "shaft_speed_rpm", "{answer}");
    let message = answer["error"]["message"].as_str().unwrap();
    assert!(
        message.starts_with("shaft_speed_rpm is required: the estimate within [") && message.contains("not confident"),
        "{message}"
    );

    // A search range of the caller's is searched (and reported as searched); a malformed one is refused by name.
    let url = server.url("/v1/diagnose?sample_rate_hz=12000&speed_range_rpm=1700:1900");
    let response = c.post(&url).header("content-type", "application/octet-stream").body(support::f32_body(&record));
    let response = response.send().await.unwrap();
    assert_eq!(response.status().as_u16(), 200);
    let answer: Value = response.json().await.unwrap();
    let rpm = answer["speed"]["rpm"].as_f64().unwrap();
    assert!((rpm - IR007_RPM).abs() / IR007_RPM < 0.005, "{answer}");
    assert_eq!(answer["speed"]["source"], "estimated", "{answer}");
    let url = server.url("/v1/diagnose?sample_rate_hz=12000&speed_range_rpm=fast");
    let response = c.post(&url).header("content-type", "application/octet-stream").body(support::f32_body(&record));
    let response = response.send().await.unwrap();
    assert_eq!(response.status().as_u16(), 422);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["error"]["field"], "speed_range_rpm", "{answer}");

    // The batch route: a file without a speed, no form speed.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("ir007.npy");
    spall::formats::npy::write_npy(&file, &record, spall::formats::npy::NpyDtype::F64).unwrap();
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", FS_HZ.to_string())
        .part("file", reqwest::multipart::Part::bytes(std::fs::read(&file).unwrap()).file_name("ir007.npy"));
    let response = c.post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    assert_eq!(response.status().as_u16(), 200);
    let batch: Value = response.json().await.unwrap();
    let entry = &batch["results"][0]["diagnosis"];
    assert_eq!(
        (entry["label"].as_str(), entry["speed"]["source"].as_str()),
        (Some("inner_race"), Some("estimated")),
        "{batch}"
    );
    server.stop().await;
}

#[test]
fn spall_diagnose_estimates_the_speed_without_rpm() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("ir007.npy");
    spall::formats::npy::write_npy(&file, &ir007(), spall::formats::npy::NpyDtype::F64).unwrap();
    let spall = |extra: &[&str]| {
        let mut args = vec!["diagnose", file.to_str().unwrap(), "--sample-rate-hz", "12000"];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_spall")).args(&args).output().unwrap()
    };
    let out = spall(&["--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let results: Value = serde_json::from_slice(&out.stdout).unwrap();
    let d = &results[0]["diagnosis"];
    assert_eq!((d["label"].as_str(), d["speed"]["source"].as_str()), (Some("inner_race"), Some("estimated")), "{d}");
    assert!((d["speed"]["rpm"].as_f64().unwrap() - IR007_RPM).abs() / IR007_RPM < 0.005, "{d}");

    let out = spall(&["--rpm", "1886.85"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("1886.8 rpm given") && table.contains("speed_mismatch"), "{table}");

    let noise_file = dir.path().join("noise.npy");
    spall::formats::npy::write_npy(&noise_file, &noise(24_000, 5), spall::formats::npy::NpyDtype::F64).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spall"))
        .args(["diagnose", noise_file.to_str().unwrap(), "--sample-rate-hz", "12000"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("the shaft speed is required") && text.contains("not confident"), "{text}");
}

/// A record of `seconds` whose speed ramps linearly from `first_rpm` to `last_rpm` (shaft harmonics 1-12 in noise).
fn ramped_speed(seconds: f64, first_rpm: f64, last_rpm: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phases: Vec<f64> = (0..12).map(|_| rng.random_range(0.0..TAU)).collect();
    let n = (seconds * FS_HZ) as usize;
    let (f_first, f_last) = (first_rpm / 60.0, last_rpm / 60.0);
    let mut x = noise(n, seed + 1).into_iter().map(|v| 0.2 * v).collect::<Vec<f64>>();
    for (i, v) in x.iter_mut().enumerate() {
        let t = i as f64 / FS_HZ;
        // The shaft angle is the integral of the ramping frequency.
        let turns = f_first * t + (f_last - f_first) * t * t / (2.0 * seconds);
        *v += phases
            .iter()
            .enumerate()
            .map(|(k, p)| (TAU * (k + 1) as f64 * turns + p).sin() / ((k + 1) as f64).sqrt())
            .sum::<f64>();
    }
    x
}

/// The speed checks a diagnosis runs from its windows' transforms (records at the model's rate) give what the
/// estimator gives on the record and its windows directly: the record's estimate, and the `speed_varies` warning
/// or its absence, for records of one window, one window and a tail, and several windows, steady and ramping.
#[test]
fn shared_window_transforms_give_the_estimator_s_answers() {
    use spall::diagnosis::{diagnose, DiagnoseOptions, SpeedInput, WarningCode};
    use spall::dsp::{estimate_shaft_speed, estimate_speed_drift, SpeedEstimatorValidParams, SpeedPrior};

    let model = spall::model_file::load(Path::new("models/default.spall")).unwrap();
    let rate = spall::domain::SampleRate::new(FS_HZ).unwrap();
    let [lo, hi] = model.metadata.training.shaft_speed_rpm_range.rpm();
    let prior = SpeedPrior::from_rpm(lo, hi).unwrap().widened(spall::diagnosis::TRAINING_RANGE_WIDENING).unwrap();
    let params = SpeedEstimatorValidParams::default();
    let (tolerance, _) = spall::diagnosis::speed_tolerance(&model);
    let window_s = model.metadata.training.window_s;
    let mut varied = 0;
    for (case, (seconds, last_rpm)) in
        [(1.0, 1750.0), (1.5, 1750.0), (2.0, 1750.0), (5.0, 1750.0), (5.0, 1850.0), (8.0, 1650.0)]
            .into_iter()
            .enumerate()
    {
        let record = ramped_speed(seconds, 1750.0, last_rpm, 40 + case as u64);
        let shaft = spall::domain::ShaftSpeed::from_rpm(1750.0).unwrap();
        let answer = diagnose(&model, &record, rate, shaft, DiagnoseOptions::default()).unwrap();
        let reference = estimate_shaft_speed(&record, rate, prior, &params).unwrap();
        let estimate_rpm = answer.speed.estimate_rpm.unwrap();
        assert!(
            (estimate_rpm - reference.speed.rpm()).abs() < 1e-6,
            "{seconds} s: {estimate_rpm} rpm from the windows, {} from the record",
            reference.speed.rpm()
        );
        assert_eq!(answer.speed.confidence.map(|c| (c * 1e6).round()), Some((reference.confidence * 1e6).round()));
        let drift = estimate_speed_drift(&record, rate, prior, &params, window_s).unwrap();
        let expected = drift.as_ref().is_some_and(|d| d.varies(tolerance));
        let warned = answer.warnings.iter().find(|w| w.code == WarningCode::SpeedVaries);
        assert_eq!(warned.is_some(), expected, "{seconds} s to {last_rpm} rpm: {:?} vs {drift:?}", answer.warnings);
        if let (Some(warning), Some(drift)) = (warned, drift) {
            let percent = format!("drifts by {:.2} %", drift.drift_fraction.unwrap() * 100.0);
            assert!(warning.message.contains(&percent), "{} lacks {percent}", warning.message);
            varied += 1;
        }
        // The withheld speed takes the same path for the windows.
        let withheld = spall::diagnosis::diagnose_with_speed(
            &model,
            &record,
            rate,
            SpeedInput::default(),
            DiagnoseOptions::default(),
        )
        .unwrap();
        let varies = withheld.warnings.iter().any(|w| w.code == WarningCode::SpeedVaries);
        assert_eq!(varies, expected, "{seconds} s, speed withheld: {:?}", withheld.warnings);
    }
    assert_eq!(varied, 2, "the two strong ramps vary, the rest do not");
}
