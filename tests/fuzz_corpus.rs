//! The fuzz targets' corpus replayed with the stable toolchain: every file under `fuzz/corpus/TARGET/` (the seeds and
//! what fuzzing kept) and `fuzz/regressions/TARGET/` (inputs that once crashed a target, kept after the fix) goes
//! through the target's entry point in `fuzz/exercise.rs`, the same code `cargo +nightly fuzz run TARGET` runs.

#[path = "../fuzz/exercise.rs"]
mod exercise;

use std::path::{Path, PathBuf};

const TARGETS: [(&str, fn(&[u8])); 8] = [
    ("mat", exercise::mat),
    ("wav", exercise::wav),
    ("npy", exercise::npy),
    ("csv_signal", exercise::csv_signal),
    ("manifest", exercise::manifest),
    ("dataset_spec", exercise::dataset_spec),
    ("machine", exercise::machine),
    ("model_file", exercise::model_file),
];

fn inputs(folder: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(folder) else { return Vec::new() };
    let mut files: Vec<PathBuf> = entries.filter_map(Result::ok).map(|e| e.path()).filter(|p| p.is_file()).collect();
    files.sort();
    files
}

#[test]
fn every_corpus_and_regression_input_is_answered_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    for (target, run) in TARGETS {
        let corpus = inputs(&root.join("corpus").join(target));
        assert!(!corpus.is_empty(), "fuzz/corpus/{target}/ holds no seed: every target ships its seed corpus");
        let regressions = inputs(&root.join("regressions").join(target));
        for file in corpus.iter().chain(&regressions) {
            let data = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            run(&data);
        }
        println!("{target}: {} corpus inputs, {} regressions", corpus.len(), regressions.len());
    }
}

#[test]
fn the_seed_corpus_reaches_the_parsers_past_their_first_check() {
    // A seed corpus of inputs that all fail at the magic bytes would fuzz nothing but the magic bytes: each reader's
    // seeds hold at least one file it reads.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    for (target, name) in [("mat", "seed.mat"), ("wav", "seed.wav"), ("npy", "seed.npy"), ("csv_signal", "seed.csv")] {
        let readable = inputs(&root.join(target)).iter().any(|file| {
            let data = std::fs::read(file).unwrap_or_default();
            let options = spall::formats::ReadOptions { channel: None, limits: exercise::FUZZ_LIMITS };
            spall::formats::read_recording_bytes(name, &data, &options).is_ok()
        });
        assert!(readable, "no seed of fuzz/corpus/{target}/ is a readable recording");
    }
    let seeds = |target: &str| -> Vec<Vec<u8>> {
        inputs(&root.join(target)).iter().map(|f| std::fs::read(f).unwrap_or_default()).collect()
    };
    let text = |data: &Vec<u8>| String::from_utf8(data.clone()).unwrap_or_default();
    let path = Path::new("seed.csv");
    assert!(seeds("manifest").iter().any(|d| spall::formats::manifest::Manifest::parse(path, path, d).is_ok()));
    assert!(seeds("dataset_spec")
        .iter()
        .any(|d| spall::dataset::DatasetSpec::from_toml("seed", &text(d)).is_ok_and(|s| s.check().is_ok())));
    assert!(seeds("machine")
        .iter()
        .any(|d| spall::machine::MachineParams::from_toml("seed", &text(d)).is_ok_and(|m| m.check().is_ok())));
    assert!(seeds("model_file").iter().any(|d| spall::model_file::from_bytes(d).is_ok()));
}
