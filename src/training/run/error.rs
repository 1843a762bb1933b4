//! The one error type of loading, training and evaluating: each names the manifest, line and file it comes from.

use super::super::TrainingError;
use crate::bearing::BearingGeometry;
use crate::classifier::ClassifierError;
use crate::domain::FaultLabel;
use crate::dsp::{DspError, ResampleError};
use crate::formats::manifest::ManifestError;
use crate::model_file::ModelFileError;

/// Errors of loading, training and evaluating; each names the manifest, line and file it comes from.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("no manifest given")]
    NoManifests,
    #[error("healthy baseline: {source}")]
    Baseline { source: crate::baseline::BaselineError },
    #[error(
        "{manifest}: line {line}: a baseline manifest lists healthy recordings only, this row is labelled {label}"
    )]
    NotHealthy { manifest: String, line: u64, label: FaultLabel },
    #[error("{manifest}: lists no recordings")]
    EmptyManifest { manifest: String },
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    #[error("{manifest}: line {line}, column '{column}': '{value}' {reason}")]
    Field { manifest: String, line: u64, column: String, value: String, reason: String },
    #[error("{manifest}: line {line}: {file}: {source}")]
    Windows {
        manifest: String,
        line: u64,
        file: String,
        #[source]
        source: TrainingError,
    },
    #[error("{manifest}: line {line}: {file}: scanning for acquisition glitches: {source}")]
    Glitches {
        manifest: String,
        line: u64,
        file: String,
        #[source]
        source: DspError,
    },
    #[error(
        "{manifest}: line {line}: {file}: the part used has {dropouts} dropout(s) (runs of one repeated value: a lost \
         connection or a stuck converter), the first {first_len_s:.4} s long at {first_start_s:.4} s into the \
         record: leave them out with start_s and end_s"
    )]
    Dropout { manifest: String, line: u64, file: String, dropouts: usize, first_start_s: f64, first_len_s: f64 },
    #[error("{manifest}: line {line}: {file}: window at {start_s} s: {source}")]
    Spectrum {
        manifest: String,
        line: u64,
        file: String,
        start_s: f64,
        #[source]
        source: DspError,
    },
    #[error(
        "{manifest}: line {line}: {file} is sampled at {sample_rate_hz} Hz, below the set's {target_hz} Hz: its \
         envelope would miss the band the others cover; give a target rate (--sample-rate-hz) no higher than it"
    )]
    Resample { manifest: String, line: u64, file: String, sample_rate_hz: f64, target_hz: f64 },
    #[error("{manifest}: line {line}: {file}: resampling to {target_hz} Hz: {source}")]
    Resampling {
        manifest: String,
        line: u64,
        file: String,
        target_hz: f64,
        #[source]
        source: ResampleError,
    },
    #[error("target sample rate {target_hz} Hz: {source}")]
    TargetRate {
        target_hz: f64,
        #[source]
        source: crate::domain::DomainError,
    },
    #[error("{manifest}: line {line}: bearing '{text}': {reason}")]
    Bearing { manifest: String, line: u64, text: String, reason: String },
    #[error("{manifest}: line {line} says the bearing is {found:?} but an earlier row says {earlier:?}")]
    BearingConflict { manifest: String, line: u64, found: Box<BearingGeometry>, earlier: Box<BearingGeometry> },
    #[error(
        "the manifests do not say which bearing this is (no 'geometry' or parseable 'bearing' column); give --geometry"
    )]
    NoBearing,
    #[error("the training set has only {label}; a model needs at least two classes")]
    OneClass { label: FaultLabel },
    #[error("an ensemble needs at least one draw (one set of training manifests per member), got none")]
    NoDraws,
    #[error("an ensemble of {draws} members is more than the {max} a model file holds")]
    TooManyDraws { draws: usize, max: usize },
    #[error("ensemble member {member} is trained on classes {found:?}, but member 1 on {expected:?}")]
    MemberClasses { member: usize, found: Vec<FaultLabel>, expected: Vec<FaultLabel> },
    #[error("ensemble member {member}'s manifests state bearing {found:?}, but member 1's {expected:?}")]
    MemberBearing { member: usize, found: Box<BearingGeometry>, expected: Box<BearingGeometry> },
    #[error("cancelled")]
    Cancelled,
    #[error(transparent)]
    Training(#[from] TrainingError),
    #[error("diagnosing the windows failed: {0}")]
    Classifier(#[from] ClassifierError),
    #[error(transparent)]
    ModelFile(#[from] ModelFileError),
}
