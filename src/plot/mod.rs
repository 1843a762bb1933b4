//! Pictures of the evidence as SVG: the envelope spectrum in shaft orders with the bearing's characteristic lines
//! marked and labelled with their peak-to-background, and the confusion matrix of an evaluation.
//!
//! Pure and synchronous, with input types of its own ([`Spectrum`], [`Marker`], [`Caption`],
//! [`ConfusionFigure`]) so that any caller (the CLI, the service, a report) fills them from whatever it computed.
//! Settings follow the crate's shape: [`SpectrumPlotParams`] -> `check()` -> [`SpectrumPlot`] -> `render`.
//! The SVG is hand-written (see the README's design section for the measurement behind that choice): one
//! self-contained document, no script, no external font or image, every text escaped.
//!
//! - [`spectrum`]: the envelope spectrum figure and its input types.
//! - [`markers`]: the bearing's lines as markers, and their peak-to-background from the line encoder.
//! - [`record`]: one record's envelope spectrum with its lines, from `dsp` and the line encoder (`spall envelope
//!   --plot`).
//! - [`diagnosis`]: a diagnosis's evidence spectrum (the record's mean or one window's) with its line features as
//!   markers and its answer in the caption (`spall diagnose --plot`, `POST /v1/diagnose` as `image/svg+xml`).
//! - [`confusion`]: the confusion matrix figure.
//! - `svg`: the small writer both figures use.

pub mod confusion;
pub mod diagnosis;
pub mod markers;
pub mod record;
pub mod spectrum;
mod svg;

pub use confusion::ConfusionFigure;
pub use diagnosis::diagnosis_svg;
pub use markers::{bearing_markers, line_markers};
pub use record::{EnvelopePicture, MarkedLines};
pub use spectrum::{
    band_description, Caption, LineName, Marker, Score, Spectrum, SpectrumFigure, SpectrumPlot, SpectrumPlotParams,
};

/// What makes a figure impossible to draw; each names the input at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    #[error("spectrum: {orders} orders but {amplitudes} amplitudes; give one amplitude per order")]
    LengthMismatch { orders: usize, amplitudes: usize },
    #[error("spectrum: {points} points; a spectrum needs at least 2")]
    TooFewPoints { points: usize },
    #[error("{what} {index} is {value}; it must be a finite number")]
    NonFinite { what: &'static str, index: usize, value: f64 },
    #[error("spectrum: order {index} ({value}) is not above the one before it; orders must increase from 0 or more")]
    OrdersNotIncreasing { index: usize, value: f64 },
    #[error("{field} must be {expected}, got {value}")]
    InvalidParam { field: &'static str, expected: &'static str, value: f64 },
    #[error("{markers} markers; a figure takes at most {max}")]
    TooManyMarkers { markers: usize, max: usize },
    #[error("confusion matrix: {classes} classes but {rows} rows; give one row per class")]
    RowCount { classes: usize, rows: usize },
    #[error("confusion matrix: row {row} has {columns} counts; give one per class ({classes})")]
    ColumnCount { row: usize, columns: usize, classes: usize },
    #[error("confusion matrix: {classes} classes; draw between 1 and {max}")]
    ClassCount { classes: usize, max: usize },
    #[error("the diagnosis carries no evidence spectrum; diagnose with the evidence included to draw it")]
    NoEvidence,
    #[error("line encoder: {source}")]
    LineEncoder { source: crate::features::FeatureError },
}
