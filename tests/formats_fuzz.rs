//! Random byte mutations and truncations of real files never panic: the readers return a recording or a typed error.
//! Seeded (a fixed proptest seed), so a failure reproduces; the cases are few enough for CI.

mod formats_common;

use std::path::Path;

use proptest::prelude::*;
use spall::formats::{list_channels_bytes, read_recording_bytes, ReadLimits, ReadOptions};

fn fixture(path: &str) -> Vec<u8> {
    std::fs::read(Path::new(path)).unwrap()
}

/// Small limits keep each case fast and also exercise the limit paths.
fn limits() -> ReadLimits {
    ReadLimits {
        max_samples: 1 << 20,
        max_element_bytes: 16 << 20,
        max_decompressed_bytes: 32 << 20,
        max_depth: 16,
        max_nodes: 100_000,
        ..ReadLimits::default()
    }
}

fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8)], cut: Option<usize>) -> Vec<u8> {
    let len = bytes.len();
    for &(at, value) in edits {
        bytes[at % len] = value;
    }
    if let Some(cut) = cut {
        bytes.truncate(cut % (len + 1));
    }
    bytes
}

fn exercise(name: &str, bytes: &[u8], channels: &[&str]) {
    let _ = list_channels_bytes(name, bytes, &limits());
    for channel in channels {
        let opts = ReadOptions { channel: (!channel.is_empty()).then(|| channel.to_string()), limits: limits() };
        if let Ok(rec) = read_recording_bytes(name, bytes, &opts) {
            assert!(!rec.samples.is_empty() && rec.samples.iter().all(|x| x.is_finite()));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5BA1_1F0E),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_uncompressed_mat_never_panics(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..16),
        cut in proptest::option::of(any::<usize>()),
    ) {
        let bytes = mutate(fixture("tests/fixtures/formats/classes.mat"), &edits, cut);
        exercise("m.mat", &bytes, &["", "d", "sa(2).Data", "c{1}", "bearing.gs"]);
    }

    #[test]
    fn mutated_compressed_mat_never_panics(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in proptest::option::of(any::<usize>()),
    ) {
        let bytes = mutate(fixture("tests/fixtures/formats/classes_z.mat"), &edits, cut);
        exercise("z.mat", &bytes, &["d", "sa(1).Data"]);
    }

    #[test]
    fn mutated_structure_inside_a_compressed_element_never_panics(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in proptest::option::of(any::<usize>()),
    ) {
        // Mutate the inflated element, then compress it, so the damage reaches the parser instead of stopping at zlib.
        let mat = formats_common::Mat::LE;
        let inner = mat.structure(
            "s",
            &["Name", "Data"],
            &[vec![mat.chars("", "vibration_1"), mat.doubles("", &[0.5, -0.5, 0.25])]],
        );
        let damaged = mutate(inner, &edits, cut);
        let bytes = mat.file(formats_common::MATLAB_HEADER, &[mat.compressed(&damaged)]);
        exercise("c.mat", &bytes, &["", "s.Data", "s.Name"]);
    }

    #[test]
    fn mutated_paderborn_file_never_panics(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..4),
        cut in proptest::option::of(any::<usize>()),
    ) {
        // A zlib-compressed Paderborn-layout file cut short by tests/fixtures/make_cuts.py.
        let bytes = mutate(fixture("tests/fixtures/paderborn-layout/N15_M07_F10_KA99_1.mat"), &edits, cut);
        exercise("N15_M07_F10_KA99_1.mat", &bytes, &[""]);
    }

    #[test]
    fn mutated_wav_npy_csv_never_panic(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in proptest::option::of(any::<usize>()),
    ) {
        let samples: Vec<f64> = (0..64).map(|i| f64::from(i) * 0.01).collect();
        let wav = spall::formats::wav::wav_f32_bytes("w.wav", &samples, spall::domain::SampleRate::new(8000.0).unwrap()).unwrap();
        let npy = spall::formats::npy::npy_bytes(&samples, spall::formats::npy::NpyDtype::F64);
        let csv = spall::formats::csv_signal::csv_text("c.csv", "accel_g", &samples).unwrap().into_bytes();
        exercise("w.wav", &mutate(wav, &edits, cut), &["", "0", "1"]);
        exercise("n.npy", &mutate(npy, &edits, cut), &["", "0", "1"]);
        exercise("c.csv", &mutate(csv, &edits, cut), &["", "accel_g", "1"]);
    }
}
