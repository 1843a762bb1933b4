#![no_main]
//! Fuzz target `wav`: see `fuzz/exercise.rs`.

#[path = "../exercise.rs"]
#[allow(dead_code, reason = "each target uses one of the shared entry points")]
mod exercise;

libfuzzer_sys::fuzz_target!(|data: &[u8]| exercise::wav(data));
