#![no_main]
//! Fuzz target `wav`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::wav(data));
