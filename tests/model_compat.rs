//! Model files written by earlier versions of spall still load and diagnose, as one-member ensembles.
//!
//! `tests/fixtures/models/default-format2-0b6d0ed.spall` is the default model shipped at commit 0b6d0ed (format
//! version 2: a line encoder that reads the shaft lines, RBF kernel), kept byte for byte as it was written;
//! `tests/fixtures/models/default-format3-125c952.spall` the one shipped at commit 125c952 (format 3: the line encoder
//! without the shaft lines, linear kernel).

use spall::domain::{SampleRate, ShaftSpeed};
use spall::features::EncoderParams;

#[test]
fn a_format_2_line_model_as_shipped_loads_reads_its_shaft_lines_and_diagnoses() {
    let model = spall::model_file::load(std::path::Path::new("tests/fixtures/models/default-format2-0b6d0ed.spall"))
        .expect("the format-2 default model of commit 0b6d0ed loads");
    let EncoderParams::Lines(lines) = model.metadata.encoder else { panic!("{:?}", model.metadata.encoder) };
    assert!(lines.shaft_lines, "a format-2 line encoder reads the shaft lines");
    assert_eq!((lines.harmonics, lines.tolerance, lines.background_orders), (5, 0.01, 2.0));
    assert_eq!(model.pipeline.encoder().n_features(), 28);
    assert_eq!(model.metadata.created_at.to_string(), "2026-12-13T11:16:40Z");

    // The outer race record it was shown to call right (docs of that commit: OR007 80/80).
    let path = "tests/fixtures/cwru/12k_Drive_End_OR007@6_0_130.mat";
    let options = spall::formats::ReadOptions::default();
    let recording = spall::formats::read_recording(std::path::Path::new(path), &options).unwrap();
    let samples = &recording.samples[..12_000];
    let rate = SampleRate::new(12_000.0).unwrap();
    let shaft = ShaftSpeed::from_rpm(1796.0).unwrap();
    let options = spall::diagnosis::DiagnoseOptions::default();
    let answer = spall::diagnosis::diagnose(&model, samples, rate, shaft, options).unwrap();
    assert_eq!(answer.label, spall::domain::FaultLabel::OuterRace, "{answer:?}");
}

/// The default model shipped at commit 125c952 (format 3, one pipeline), kept byte for byte, loads as a one-member
/// ensemble and answers with agreement 1; packed as a format-4 ensemble of itself twice it answers the same scores.
#[test]
fn a_format_3_model_is_a_one_member_ensemble_and_format_4_holds_members() {
    let path = std::path::Path::new("tests/fixtures/models/default-format3-125c952.spall");
    let bytes = std::fs::read(path).unwrap();
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    let model = spall::model_file::from_bytes(&bytes).expect("the shipped model loads");
    assert_eq!(model.member_count(), 1);
    assert_eq!(model.metadata.ensemble, None);

    let recording = spall::formats::read_recording(
        std::path::Path::new("tests/fixtures/answers/or007_0_130_1s_2s.npy"),
        &spall::formats::ReadOptions::default(),
    )
    .unwrap();
    let rate = SampleRate::new(12_000.0).unwrap();
    let shaft = ShaftSpeed::from_rpm(1796.0).unwrap();
    let options = spall::diagnosis::DiagnoseOptions::default();
    let single = spall::diagnosis::diagnose(&model, &recording.samples, rate, shaft, options).unwrap();
    assert_eq!(single.label, spall::domain::FaultLabel::OuterRace);
    assert_eq!(single.agreement, 1.0);
    assert!(single.windows.iter().all(|w| w.agreement == 1.0));

    let member = spall::model_file::MemberSummary {
        manifest_hash: model.metadata.training.manifest_hash.clone(),
        windows_per_label: model.metadata.training.windows_per_label.clone(),
        encoder: model.metadata.encoder,
        svm: model.metadata.svm,
        cross_validation: model.metadata.cross_validation.clone(),
    };
    let metadata = model.metadata.clone().with_ensemble(vec![member.clone(), member]);
    let packed =
        spall::model_file::ensemble_to_bytes(&metadata, &model.pipeline, std::slice::from_ref(&model.pipeline))
            .unwrap();
    assert_eq!(u32::from_le_bytes(packed[8..12].try_into().unwrap()), spall::model_file::FORMAT_VERSION);
    assert_eq!(version, 3);
    let twice = spall::model_file::from_bytes(&packed).unwrap();
    assert_eq!(twice.member_count(), 2);
    let answer = spall::diagnosis::diagnose(&twice, &recording.samples, rate, shaft, options).unwrap();
    assert_eq!(answer.label, single.label);
    assert_eq!(answer.agreement, 1.0);
    for (class, score) in &single.scores {
        assert!((answer.scores[class] - score).abs() < 1e-15, "{class}: {} vs {score}", answer.scores[class]);
    }
}
