#![no_main]
//! Fuzz target `mat`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::mat(data));
