//! Model files written by earlier versions of spall still load and diagnose.
//!
//! `tests/fixtures/models/default-format2-0b6d0ed.spall` is the default model shipped at commit 0b6d0ed (format
//! version 2: a line encoder that reads the shaft lines, RBF kernel), kept byte for byte as it was written.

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
