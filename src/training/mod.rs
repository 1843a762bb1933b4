//! Training: windows, grouped cross-validation, Bayesian optimisation of the pipeline's parameters and the
//! arithmetic of evaluation; ensembles of models trained on different simulated-set draws ([`ensemble`]).
//!
//! Conventions:
//! - a sample is one window of a record; windows of one record share the record's group (the physical bearing),
//!   and a group is never on both sides of a split;
//! - errors are fractions of windows misclassified, in [0, 1]; log-losses are natural logs of the probability given
//!   to the true class, clamped at [`MIN_PROBABILITY`] so a confident mistake costs a bounded amount;
//! - every random draw comes from a ChaCha8 generator seeded by the caller.

pub mod bayesopt;
pub mod cv;
pub mod ensemble;
pub mod evaluate;
pub mod run;
pub mod search;
pub mod windows;

/// Smallest probability a log-loss uses, LIBSVM's own clamp for pairwise probabilities.
pub const MIN_PROBABILITY: f64 = 1e-7;

/// Errors from training and evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainingError {
    #[error("leave-one-group-out needs at least two groups, got {groups}")]
    TooFewGroups { groups: usize },
    #[error("{what} has {got} entries, expected {expected} (one per sample)")]
    LengthMismatch { what: &'static str, got: usize, expected: usize },
    #[error("no samples")]
    NoSamples,
    #[error("window length must be a finite number of seconds above 0, got {window_s}")]
    WindowLength { window_s: f64 },
    #[error("a record of {n_samples} samples at {sample_rate_hz} Hz is shorter than one {window_s} s window")]
    RecordShorterThanWindow { n_samples: usize, sample_rate_hz: f64, window_s: f64 },
    #[error("search dimension '{name}': {reason}")]
    BadDimension { name: String, reason: String },
    #[error("search point: dimension '{dimension}' {reason}")]
    ImpossiblePoint { dimension: String, reason: String },
    #[error("optimiser setting '{field}' must be {expected}, got {value}")]
    BadSetting { field: &'static str, expected: &'static str, value: f64 },
    #[error("no point of the search space is feasible: {reason}")]
    NothingFeasible { reason: String },
    #[error("fitting the final pipeline failed: {0}")]
    Classifier(#[from] crate::classifier::ClassifierError),
}
