#![no_main]
//! Fuzz target `dataset_spec`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::dataset_spec(data));
