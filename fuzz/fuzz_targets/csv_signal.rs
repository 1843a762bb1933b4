#![no_main]
//! Fuzz target `csv_signal`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::csv_signal(data));
