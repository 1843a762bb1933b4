//! Step 0, the shaft speed: the caller's (or the file's) when given, checked against the speed read from the
//! record's own spectrum ([`crate::dsp::estimate_shaft_speed`]); the estimate itself when none is given and it is
//! confident. One estimate per record on the record as acquired; the drift check reuses the model's windows.

use serde::Serialize;

use super::error::{DiagnosisError, SpeedUnknown};
use super::warning::{Warning, WarningCode};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{estimate_shaft_speed, estimate_speed_drift, SpeedEstimate, SpeedEstimatorValidParams, SpeedPrior};
use crate::features::EncoderValidParams;
use crate::model_file::ModelFile;

/// How much the model's training speed range is widened for the default search range.
pub const TRAINING_RANGE_WIDENING: f64 = 0.10;

/// Where the speed a record was diagnosed at came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedSource {
    /// The caller stated it (a flag, a field).
    Given,
    /// The record's file stated it.
    File,
    /// Read from the record's spectrum.
    Estimated,
}

impl SpeedSource {
    /// The name the source is serialised as.
    pub fn as_str(self) -> &'static str {
        match self {
            SpeedSource::Given => "given",
            SpeedSource::File => "file",
            SpeedSource::Estimated => "estimated",
        }
    }
}

/// What the caller knows of the shaft speed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedInput {
    /// The speed and where it came from; `None` to estimate it.
    pub stated: Option<(ShaftSpeed, SpeedSource)>,
    /// The range to search; `None` for the model's training range widened by [`TRAINING_RANGE_WIDENING`].
    pub range: Option<SpeedPrior>,
}

impl SpeedInput {
    /// A speed the caller stated.
    pub fn given(shaft: ShaftSpeed) -> Self {
        Self { stated: Some((shaft, SpeedSource::Given)), range: None }
    }
}

/// The speed a record was diagnosed at, and what its spectrum says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedReading {
    pub rpm: f64,
    pub source: SpeedSource,
    /// The estimate from the record's spectrum; `None` when the record cannot be searched (too short, a rate too
    /// low for the range).
    pub estimate_rpm: Option<f64>,
    pub confidence: Option<f64>,
}

/// The speed to diagnose at, its reading, and the warnings about it.
pub(super) struct ResolvedSpeed {
    pub(super) shaft: ShaftSpeed,
    pub(super) reading: SpeedReading,
    pub(super) warnings: Vec<Warning>,
}

/// The slip the model's features absorb, as a fraction of the speed, and what the figure is.
pub fn speed_tolerance(model: &ModelFile) -> (f64, &'static str) {
    match model.pipeline.encoder() {
        EncoderValidParams::Lines(lines) => (lines.params().tolerance, "the model's line tolerance"),
        EncoderValidParams::Bands(bands) => {
            let bpfi = model.metadata.bearing.characteristic_orders().bpfi;
            (bands.params().span_orders / 2.0 / bpfi, "half the model's band span at BPFI")
        }
    }
}

/// The search range: the caller's, else the model's training range widened.
fn search_range(model: &ModelFile, range: Option<SpeedPrior>) -> Result<SpeedPrior, DiagnosisError> {
    if let Some(range) = range {
        return Ok(range);
    }
    let [lo, hi] = model.metadata.training.shaft_speed_rpm_range.rpm();
    // A model trained at one speed still has a range to search: that speed, widened like any other range.
    let prior = if hi > lo { SpeedPrior::from_rpm(lo, hi) } else { SpeedPrior::from_rpm(lo * 0.999, lo * 1.001) };
    prior.and_then(|p| p.widened(TRAINING_RANGE_WIDENING)).map_err(|source| DiagnosisError::SpeedRange { source })
}

/// Decide the speed of `samples` (the record as acquired) from `input`. See the module docs.
pub(super) fn resolve_speed(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    input: SpeedInput,
    window_s: f64,
) -> Result<ResolvedSpeed, DiagnosisError> {
    let prior = search_range(model, input.range)?;
    let params = SpeedEstimatorValidParams::default();
    let estimate = estimate_shaft_speed(samples, sample_rate, prior, &params);
    let Some((shaft, source)) = input.stated else {
        let estimate = estimate
            .map_err(|source| DiagnosisError::SpeedRequired { reason: SpeedUnknown::Unsearchable { source } })?;
        if !estimate.confident {
            let [low_rpm, high_rpm]: [f64; 2] = prior.into();
            let reason = SpeedUnknown::NotConfident { low_rpm, high_rpm, confidence: estimate.confidence };
            return Err(DiagnosisError::SpeedRequired { reason });
        }
        let shaft = estimate.speed;
        let warnings = drift_warning(model, samples, sample_rate, prior, &params, window_s).into_iter().collect();
        let reading = reading(shaft, SpeedSource::Estimated, Some(&estimate));
        return Ok(ResolvedSpeed { shaft, reading, warnings });
    };
    let estimate = estimate.ok();
    let mut warnings: Vec<Warning> =
        estimate.as_ref().and_then(|e| mismatch_warning(model, shaft, e)).into_iter().collect();
    warnings.extend(drift_warning(model, samples, sample_rate, prior, &params, window_s));
    Ok(ResolvedSpeed { shaft, reading: reading(shaft, source, estimate.as_ref()), warnings })
}

fn reading(shaft: ShaftSpeed, source: SpeedSource, estimate: Option<&SpeedEstimate>) -> SpeedReading {
    SpeedReading {
        rpm: shaft.rpm(),
        source,
        estimate_rpm: estimate.map(|e| e.speed.rpm()),
        confidence: estimate.map(|e| e.confidence),
    }
}

/// `speed_mismatch` when a confident estimate is further from the stated speed than the model's features absorb.
fn mismatch_warning(model: &ModelFile, stated: ShaftSpeed, estimate: &SpeedEstimate) -> Option<Warning> {
    let (tolerance, figure) = speed_tolerance(model);
    let off = (estimate.speed.rpm() - stated.rpm()) / stated.rpm();
    (estimate.confident && off.abs() > tolerance).then(|| {
        Warning::new(
            WarningCode::SpeedMismatch,
            format!(
                "the record's spectrum says {:.1} rpm (confidence {:.3}), {:+.2} % from the {:.1} rpm stated: more \
                 than {figure} ({:.2} %), so the characteristic lines may be read beside their peaks",
                estimate.speed.rpm(),
                estimate.confidence,
                off * 100.0,
                stated.rpm(),
                tolerance * 100.0
            ),
        )
    })
}

/// `speed_varies` when the speed over the record's windows drifts by more than the model's features absorb. A record
/// of fewer than two windows, or one whose windows cannot be searched, has no drift to report.
fn drift_warning(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    prior: SpeedPrior,
    params: &SpeedEstimatorValidParams,
    window_s: f64,
) -> Option<Warning> {
    let drift = estimate_speed_drift(samples, sample_rate, prior, params, window_s).ok().flatten()?;
    let (tolerance, figure) = speed_tolerance(model);
    let fraction = drift.drift_fraction?;
    drift.varies(tolerance).then(|| {
        Warning::new(
            WarningCode::SpeedVaries,
            format!(
                "the shaft speed drifts by {:.2} % over the record's {} s windows (median {:.1} rpm), more than {figure} \
                 ({:.2} %): the record's windows were not all at one speed",
                fraction * 100.0,
                drift.window_s,
                drift.median_rpm.unwrap_or(f64::NAN),
                tolerance * 100.0
            ),
        )
    })
}
