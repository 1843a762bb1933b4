//! Ensembles over training-set draws: `train_ensemble` (one search per member) -> model file (format 4, members)
//! -> diagnosis with the members' mean and `agreement`, through the library, the `spall train --members` / `spall diagnose` commands and
//! the HTTP service.
//!
//! Each draw is its own seeded set of [`support::synthetic_signal`] recordings (two bearings per class).

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use spall::domain::{FaultLabel, SampleRate, ShaftSpeed};
use spall::formats::npy::{write_npy, NpyDtype};
use spall::model_file::ModelFile;
use spall::training::ensemble::train_ensemble;
use spall::training::run::{train_from_manifests, RunError, TrainOptions, TrainValidOptions};
use support::{synthetic_signal, FS_HZ, RPM};

const CLASSES: [FaultLabel; 3] = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];

/// One draw: a 3 s recording per (class, bearing), two bearings per class, and its manifest.
fn write_draw(dir: &Path, name: &str, classes: &[FaultLabel], seed: u64) -> PathBuf {
    let mut csv = String::from("file,label,group,rpm,sample_rate_hz,channel,geometry\n");
    for (k, &label) in classes.iter().enumerate() {
        for g in 0..2u64 {
            let file = format!("{name}-{label}-{g}.npy");
            let samples = synthetic_signal(label, 3.0, seed * 1000 + k as u64 * 10 + g);
            write_npy(&dir.join(&file), &samples, NpyDtype::F64).unwrap();
            csv.push_str(&format!("{file},{label},{name}-{label}-{g},{RPM},{FS_HZ},,6205-cwru-de\n"));
        }
    }
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, csv).unwrap();
    path
}

fn options() -> TrainValidOptions {
    TrainOptions { calls: 4, initial_points: Some(3), seed: 5, ..TrainOptions::for_simulated_faults() }.check().unwrap()
}

fn no_cancel() -> AtomicBool {
    AtomicBool::new(false)
}

/// Index of the largest entry, the first on a tie.
fn argmax(p: &[f64]) -> usize {
    (1..p.len()).fold(0, |b, k| if p[k] > p[b] { k } else { b })
}

#[test]
fn an_ensemble_has_one_member_per_draw_and_answers_their_mean_with_its_agreement() {
    let dir = tempfile::tempdir().unwrap();
    let draws: Vec<Vec<PathBuf>> =
        (1..=3).map(|s| vec![write_draw(dir.path(), &format!("draw{s}"), &CLASSES, s)]).collect();
    let steps = std::sync::Mutex::new(Vec::new());
    let progress = |done: usize, total: usize| steps.lock().unwrap().push((done, total));
    let model = train_ensemble(&draws, &options(), &progress, &no_cancel()).unwrap();
    // Each member's own search, 4 calls each, counted one after the other.
    let expected: Vec<(usize, usize)> = (0..3).flat_map(|m| (0..=4).map(move |d| (4 * m + d, 12))).collect();
    assert_eq!(*steps.lock().unwrap(), expected);
    assert_eq!(model.other_members.len(), 2);
    let ensemble = model.metadata.ensemble.as_ref().expect("an ensemble lists its members");
    assert_eq!(ensemble.members.len(), 3);
    assert_eq!(ensemble.members[0].manifest_hash, model.metadata.training.manifest_hash);
    let hashes: std::collections::BTreeSet<&str> = ensemble.members.iter().map(|m| m.manifest_hash.as_str()).collect();
    assert_eq!(hashes.len(), 3, "one training set per member");
    for (member, pipeline) in model.other_members.iter().enumerate() {
        let summary = &ensemble.members[member + 1];
        assert_eq!(pipeline.encoder().params(), summary.encoder, "member {}", member + 2);
        assert_ne!(pipeline, &model.pipeline, "member {} is trained on its own draw", member + 2);
        assert!(summary.cross_validation.mean_error <= 0.5);
    }

    let path = dir.path().join("ensemble.spall");
    model.save(&path).unwrap();
    let loaded = spall::model_file::load(&path).unwrap();
    assert_eq!(loaded, model.to_model_file());
    assert_eq!(loaded.member_count(), 3);
    let inspected = spall::model_file::inspect(&path).unwrap();
    assert!(inspected.contains("\"ensemble\""), "{inspected}");

    let rate = SampleRate::new(FS_HZ).unwrap();
    let shaft = ShaftSpeed::from_rpm(RPM).unwrap();
    let options = spall::diagnosis::DiagnoseOptions::default();
    for (k, &label) in CLASSES.iter().enumerate() {
        let samples = synthetic_signal(label, 3.0, 77_000 + k as u64);
        let answer = spall::diagnosis::diagnose(&loaded, &samples, rate, shaft, options).unwrap();
        assert_eq!(answer.label, label, "{answer:?}");
        check_means_and_agreement(&loaded, &samples, &answer);
    }
}

/// The window scores are the members' mean; each window's agreement is the share of members whose own answer is
/// the window's label, and the record's that of each member's mean over the windows.
fn check_means_and_agreement(model: &ModelFile, samples: &[f64], answer: &spall::diagnosis::RecordDiagnosis) {
    let rate = SampleRate::new(FS_HZ).unwrap();
    let shaft = ShaftSpeed::from_rpm(RPM).unwrap();
    let classes = model.pipeline.classes();
    let window_len = (answer.window_s * FS_HZ) as usize;
    let mut record_means = vec![vec![0.0; classes.len()]; model.member_count()];
    for w in &answer.windows {
        let start = w.index * window_len;
        let window = &samples[start..start + window_len];
        let spectrum = spall::dsp::envelope_spectrum(window, rate, shaft, &model.metadata.demodulation).unwrap();
        let members: Vec<Vec<f64>> = model
            .members()
            .map(|m| m.predict_proba_features(&m.encoder().encode(&spectrum).unwrap().features).unwrap())
            .collect();
        for (k, class) in classes.iter().enumerate() {
            let mean = members.iter().map(|p| p[k]).sum::<f64>() / members.len() as f64;
            assert!((w.scores[class] - mean).abs() < 1e-12, "window {}: {} vs {mean}", w.index, w.scores[class]);
        }
        let answer_index = classes.iter().position(|c| *c == w.label).unwrap();
        let agreeing = members.iter().filter(|p| argmax(p) == answer_index).count();
        assert_eq!(w.agreement, agreeing as f64 / members.len() as f64, "window {}", w.index);
        for (mean, p) in record_means.iter_mut().zip(&members) {
            for k in 0..classes.len() {
                mean[k] += p[k] / answer.windows.len() as f64;
            }
        }
    }
    let answer_index = classes.iter().position(|c| *c == answer.label).unwrap();
    let agreeing = record_means.iter().filter(|p| argmax(p) == answer_index).count();
    assert!((answer.agreement - agreeing as f64 / record_means.len() as f64).abs() < 1e-15, "{answer:?}");
}

#[test]
fn one_draw_is_the_single_model_and_bad_draws_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let first = write_draw(dir.path(), "a", &CLASSES, 11);
    let one = train_ensemble(&[vec![first.clone()]], &options(), &|_, _| {}, &no_cancel()).unwrap();
    let single = train_from_manifests(std::slice::from_ref(&first), &options(), &|_, _| {}, &no_cancel()).unwrap();
    assert_eq!(one.metadata.ensemble, None);
    assert!(one.other_members.is_empty());
    assert_eq!((&one.pipeline, &one.best), (&single.pipeline, &single.best));
    let file = one.to_model_file();
    let rate = SampleRate::new(FS_HZ).unwrap();
    let shaft = ShaftSpeed::from_rpm(RPM).unwrap();
    let options_d = spall::diagnosis::DiagnoseOptions::default();
    let samples = synthetic_signal(FaultLabel::OuterRace, 2.0, 5);
    let answer = spall::diagnosis::diagnose(&file, &samples, rate, shaft, options_d).unwrap();
    assert_eq!(answer.agreement, 1.0);
    assert!(answer.windows.iter().all(|w| w.agreement == 1.0));

    assert!(matches!(train_ensemble(&[], &options(), &|_, _| {}, &no_cancel()), Err(RunError::NoDraws)));
    let two_classes = write_draw(dir.path(), "b", &CLASSES[..2], 12);
    let err = train_ensemble(&[vec![first.clone()], vec![two_classes]], &options(), &|_, _| {}, &no_cancel());
    match err {
        Err(e @ RunError::MemberClasses { member: 2, .. }) => assert!(e.to_string().contains("member 2"), "{e}"),
        other => panic!("{other:?}"),
    }
    let too_many = vec![vec![first]; spall::model_file::MAX_MEMBERS + 1];
    let err = train_ensemble(&too_many, &options(), &|_, _| {}, &no_cancel());
    assert!(matches!(err, Err(RunError::TooManyDraws { .. })), "{err:?}");
}

fn spall(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_spall")).args(args).current_dir(dir).output().unwrap()
}

#[test]
fn spall_train_members_and_the_diagnose_table_and_json_carry_agreement() {
    let dir = tempfile::tempdir().unwrap();
    for (name, seed) in [("a", 21), ("b", 22)] {
        write_draw(dir.path(), name, &CLASSES, seed);
    }
    let common = ["--calls", "3", "--encoder", "lines", "--shaft-lines", "false", "--kernels", "linear"];
    let mut args = vec!["train", "--members", "2", "--data", "a.csv", "--data", "b.csv", "--out", "m.spall"];
    args.extend(common);
    let out = spall(&args, dir.path());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["members"], 2);
    assert_eq!(report["member_errors"].as_array().unwrap().len(), 2);
    assert_eq!(spall::model_file::load(&dir.path().join("m.spall")).unwrap().member_count(), 2);

    let mut args = vec!["train", "--members", "2", "--data", "a.csv", "--data", "b.csv", "--data", "a.csv"];
    args.extend(["--out", "n.spall"]);
    let out = spall(&args, dir.path());
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--members 2") && stderr.contains("3 given"), "{stderr}");

    let samples = synthetic_signal(FaultLabel::InnerRace, 2.0, 9);
    write_npy(&dir.path().join("ir.npy"), &samples, NpyDtype::F64).unwrap();
    let (rpm, fs) = (RPM.to_string(), FS_HZ.to_string());
    let base = ["diagnose", "--model", "m.spall", "--rpm", &rpm, "--sample-rate-hz", &fs];
    let table = spall(&[&base[..], &["ir.npy"]].concat(), dir.path());
    assert!(table.status.success(), "{}", String::from_utf8_lossy(&table.stderr));
    let text = String::from_utf8_lossy(&table.stdout);
    let header = text.lines().next().unwrap();
    assert!(header.contains("agreement"), "{text}");
    let row = text.lines().nth(1).unwrap();
    assert!(row.contains("inner_race") && row.contains(" 1.00 "), "{text}");
    let json = spall(&[&base[..], &["--json", "ir.npy"]].concat(), dir.path());
    let json: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(json[0]["diagnosis"]["agreement"], 1.0, "{json}");
    assert!(json[0]["diagnosis"]["windows"].as_array().unwrap().iter().all(|w| w["agreement"].is_number()));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_http_answer_carries_agreement_for_the_record_and_every_window() {
    let dir = tempfile::tempdir().unwrap();
    let draws: Vec<Vec<PathBuf>> =
        (31..=32).map(|s| vec![write_draw(dir.path(), &format!("d{s}"), &CLASSES, s)]).collect();
    let model = tokio::task::spawn_blocking(move || {
        train_ensemble(&draws, &options(), &|_, _| {}, &no_cancel()).unwrap().to_bytes().unwrap()
    })
    .await
    .unwrap();
    let server = support::TestServer::start(Some(&model), None, &[]).await;
    let samples = synthetic_signal(FaultLabel::OuterRace, 2.0, 4242);
    let body = serde_json::json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": samples});
    let response = reqwest::Client::new().post(server.url("/v1/diagnose")).json(&body).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let answer: serde_json::Value = response.json().await.unwrap();
    assert_eq!(answer["label"], "outer_race", "{answer}");
    let agreement = answer["agreement"].as_f64().unwrap();
    assert!(agreement == 0.5 || agreement == 1.0, "two members: {answer}");
    for w in answer["windows"].as_array().unwrap() {
        let a = w["agreement"].as_f64().unwrap();
        assert!(a == 0.5 || a == 1.0, "{w}");
    }
    // The download is the whole ensemble: the file the service writes loads back with both members.
    let response = reqwest::Client::new().get(server.url("/v1/models/default/file")).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let downloaded = spall::model_file::from_bytes(&response.bytes().await.unwrap()).unwrap();
    assert_eq!(downloaded.member_count(), 2);
    server.stop().await;
}
