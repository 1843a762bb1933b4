//! The one error type of the classifier.

use crate::domain::FaultLabel;
use crate::features::FeatureError;

/// Errors from fitting or applying the classifier.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClassifierError {
    #[error("SVM parameter '{field}' must be {expected}, got {value}")]
    InvalidParam { field: &'static str, expected: &'static str, value: f64 },
    #[error("no training rows")]
    NoRows,
    #[error("{rows} feature rows but {labels} labels")]
    LabelCount { rows: usize, labels: usize },
    #[error("feature row {row} has {got} values, expected {expected}")]
    RowLength { row: usize, got: usize, expected: usize },
    #[error("feature row {row}, column {column} is {value}, expected a finite number")]
    NonFinite { row: usize, column: usize, value: f64 },
    #[error("training data has only the class {class}; a classifier needs at least two classes")]
    SingleClass { class: FaultLabel },
    #[error("the SVM library rejected the parameters: {reason}")]
    Backend { reason: String },
    #[error("the SVM returned no probability estimates (model has no probability calibration)")]
    NoProbabilities,
    #[error("encoding the spectrum failed: {0}")]
    Feature(#[from] FeatureError),
}
