//! Simulated training sets: a spec ([`DatasetSpec`]) becomes a plan of records, each simulated, mixed with a real
//! healthy recording, given noise, and written as a signal file plus a row of `manifest.csv`.
//!
//! Determinism: record `i` draws everything from its own ChaCha8 stream (`seed`, stream `i`), so the output does not
//! depend on the thread count, on which records run together, or on sharding: `--shard k/n` produces exactly the
//! records `i` with `i % n == k` of the unsharded run, byte for byte, and [`merge_shards`] joins the parts.
//!
//! Output folder:
//! - `signals/<group>/<record>-<label>.npy`: housing acceleration, m/s^2 (float32 by default);
//! - `manifest.csv` (or `manifest-shard-KKKK-of-NNNN.csv`): the project's manifest format, every fault and nuisance
//!   parameter as extra columns; written last, atomically: a folder without it is not a finished set;
//! - `spec.toml`: the spec as run; `summary.json`: counts per label and group, seed, wall time (the one field that
//!   differs between two runs of the same spec).
//!
//! Memory: records are generated and written one per worker thread at a time; only manifest rows are kept.
//!
//! Flow: [`DatasetSpec`] (TOML or JSON) -> [`DatasetSpec::check`] -> [`DatasetValidSpec`] -> [`generate()`] ->
//! [`DatasetSummary`]. Inside: `spec` (the fields and their checks), `plan` (records and their draws), `healthy`
//! (the real recordings), `generate` (making and writing records), `shard` (which records a run makes and the names
//! of its files), `merge` (joining shards), `summary` (the counts).

mod generate;
mod healthy;
mod merge;
mod plan;
mod shard;
mod spec;
mod summary;

use std::path::{Path, PathBuf};

pub use generate::{generate, GenerateOptions, EXTRA_COLUMNS};
pub use merge::merge_shards;
pub use shard::Shard;
pub use spec::{
    BearingSpec, DatasetSpec, DatasetValidSpec, Draw, GroupSpec, HealthySource, RecordPart, SignalFormat, MAX_RECORDS,
    MAX_SEED,
};
pub use summary::DatasetSummary;

use crate::domain::FaultLabel;
use crate::formats::manifest::ManifestError;
use crate::formats::FormatError;
use crate::simulation::SimulationError;

/// Errors from reading a spec or making a dataset; each names the field, file or record at fault.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("dataset spec field '{field}' must be {expected}, got {got}")]
    Field { field: String, expected: &'static str, got: String },
    #[error("dataset spec {source_name}: {message}")]
    Parse { source_name: String, message: String },
    #[error("unknown dataset preset '{name}': known presets are {known}")]
    UnknownPreset { name: String, known: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("healthy[{index}].file {path}: {source}")]
    Healthy { index: usize, path: PathBuf, source: Box<FormatError> },
    #[error(
        "healthy[{index}].file {path}: the part used has {dropouts} dropout(s) (runs of one repeated value: a lost \
         connection or a stuck converter), the first {first_len_s:.4} s long at {first_start_s:.4} s into it; a \
         healthy recording must have none: leave them out with healthy[{index}].start_s and end_s, or use another \
         recording"
    )]
    HealthyDropout { index: usize, path: PathBuf, dropouts: usize, first_start_s: f64, first_len_s: f64 },
    #[error("healthy[{index}].file {path} carries no sample rate; give healthy[{index}].sample_rate_hz")]
    HealthyRate { index: usize, path: PathBuf },
    #[error(
        "healthy[{index}] ({path}) is too short for group '{group}': its slice has {available_s:.3} s, a record needs \
         {needed_s:.3} s; use a longer healthy record, fewer groups or a shorter duration_s"
    )]
    HealthyTooShort { index: usize, path: PathBuf, group: String, available_s: f64, needed_s: f64 },
    #[error("record {record} (group '{group}', {label}): {source}")]
    Simulation { record: u64, group: String, label: FaultLabel, source: Box<SimulationError> },
    #[error(
        "record {record} (group '{group}', {label}): the simulated record is silent: with {radial_clearance_m} m of \
         radial clearance no ball is loaded at rest (the bearing carries {bearing_load_n:.1} N), so the shaft floats \
         and nothing excites the housing; give less clearance, more static load, a housing force (looseness), or \
         static_load_path = \"through_bearing\" in the spec's [rig] table"
    )]
    UnloadedBearing { record: u64, group: String, label: FaultLabel, radial_clearance_m: f64, bearing_load_n: f64 },
    #[error("writing {path}: {source}")]
    Write { path: PathBuf, source: Box<FormatError> },
    #[error(transparent)]
    Manifest(Box<ManifestError>),
    #[error("shard '{text}' must be K/N with 0 <= K < N, e.g. 3/10")]
    BadShard { text: String },
    #[error("merging shards: {message}")]
    Merge { message: String },
    #[error("cancelled")]
    Cancelled,
}

impl From<ManifestError> for DatasetError {
    fn from(e: ManifestError) -> Self {
        DatasetError::Manifest(Box::new(e))
    }
}

impl DatasetError {
    pub(crate) fn field(field: &str, expected: &'static str, got: String) -> Self {
        DatasetError::Field { field: field.to_string(), expected, got }
    }
}

fn write_file_atomically(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    crate::persist::write_atomically(path, bytes)
        .map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })
}
