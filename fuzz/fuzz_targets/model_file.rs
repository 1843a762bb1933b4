#![no_main]
//! Fuzz target `model_file`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::model_file(data));
