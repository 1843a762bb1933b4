//! What each fuzz target does with its input, shared by the fuzz targets (`fuzz/fuzz_targets/`) and the stable
//! replay of their corpus (`tests/fuzz_corpus.rs`): every parser a user's bytes reach, called the way the CLI and the
//! service call it. A target passes when it returns: errors are the expected answer to most inputs; a panic, an
//! abort, a hang or an allocation beyond the limits is the finding.
//!
//! The readers run under limits smaller than the defaults (`FUZZ_LIMITS`), so that an input the limits bound still
//! costs the fuzzer milliseconds; the bound itself is the same code path at any size.

use std::path::Path;

use spall::dataset::DatasetSpec;
use spall::formats::manifest::Manifest;
use spall::formats::{list_channels_bytes, read_recording_bytes, ReadLimits, ReadOptions};
use spall::machine::MachineParams;
use spall::model_file;

/// Reader limits for fuzzing: 16 MiB of file or inflated data, a million samples.
pub const FUZZ_LIMITS: ReadLimits = ReadLimits {
    max_file_bytes: 16 << 20,
    max_samples: 1_000_000,
    max_element_bytes: 16 << 20,
    max_decompressed_bytes: 16 << 20,
    max_depth: 32,
    max_nodes: 100_000,
};

/// Most channels of one file a target reads one by one after listing them.
const MAX_CHANNELS_READ: usize = 4;

/// List a file's channels, read its default channel and each listed one; whatever is read is within the limits.
fn recording(name: &str, data: &[u8]) {
    let default = ReadOptions { channel: None, limits: FUZZ_LIMITS };
    if let Ok(recording) = read_recording_bytes(name, data, &default) {
        assert!(recording.samples.len() <= FUZZ_LIMITS.max_samples, "{name}: more samples than the limit");
    }
    let Ok(channels) = list_channels_bytes(name, data, &FUZZ_LIMITS) else { return };
    for channel in channels.into_iter().take(MAX_CHANNELS_READ) {
        let options = ReadOptions { channel: Some(channel), limits: FUZZ_LIMITS };
        if let Ok(recording) = read_recording_bytes(name, data, &options) {
            assert!(recording.samples.len() <= FUZZ_LIMITS.max_samples, "{name}: more samples than the limit");
        }
    }
}

/// MATLAB level-5 files (also the CWRU and Paderborn layouts, chosen by the variables a file holds).
pub fn mat(data: &[u8]) {
    recording("fuzz.mat", data);
}

pub fn wav(data: &[u8]) {
    recording("fuzz.wav", data);
}

pub fn npy(data: &[u8]) {
    recording("fuzz.npy", data);
}

pub fn csv_signal(data: &[u8]) {
    recording("fuzz.csv", data);
}

/// A training or evaluation manifest, and the bearing each row names.
pub fn manifest(data: &[u8]) {
    let Ok(manifest) = Manifest::parse(Path::new("fuzz-manifest.csv"), Path::new("."), data) else { return };
    for entry in &manifest.entries {
        let _ = manifest.entry_bearing(entry);
    }
    let _ = manifest.to_csv();
}

/// A dataset spec, parsed and checked (nothing is simulated and no file is opened).
pub fn dataset_spec(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(spec) = DatasetSpec::from_toml("fuzz-spec.toml", text) {
        let _ = spec.check();
    }
}

/// A machine description, parsed and checked.
pub fn machine(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(params) = MachineParams::from_toml("fuzz-machine.toml", text) {
        let _ = params.check();
    }
}

/// A `.spall` model file as uploaded: the container as it comes (magic, version, lengths, checksum), and its two
/// sections behind a valid container, so the fuzzer reaches the metadata's JSON and the payload's decoding past the
/// checksum it could not otherwise forge. Input for the second: a version byte, a 16-bit metadata length, then the
/// metadata and the payload.
pub fn model_file(data: &[u8]) {
    let _ = model_file::from_bytes(data);
    if data.len() < 3 {
        return;
    }
    let version = u32::from(data[0]) % (model_file::FORMAT_VERSION + 1);
    let metadata_len = usize::from(u16::from_le_bytes([data[1], data[2]])).min(data.len() - 3);
    let (metadata, payload) = data[3..].split_at(metadata_len);
    let _ = model_file::from_bytes(&container(version, metadata, payload));
}

/// The `.spall` container around two sections (the layout `model_file`'s module docs give).
fn container(version: u32, metadata: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(model_file::MAGIC.len() + 24 + metadata.len() + payload.len());
    out.extend_from_slice(&model_file::MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(metadata.len() as u64).to_le_bytes());
    out.extend_from_slice(metadata);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}
