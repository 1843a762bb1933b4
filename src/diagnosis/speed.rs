//! Step 0, the shaft speed: the caller's (or the file's) when given, checked against the speed read from the
//! record's own spectrum ([`crate::dsp::estimate_shaft_speed`]); the estimate itself when none is given and it is
//! confident. One estimate per record on the record as acquired, and one per window for the drift check.
//!
//! [`start`] decides the speed before the windows are cut; [`SpeedStart::finish`] runs the checks after they are
//! analysed. Between the two, a diagnosis whose windows are the record's own at its acquired rate estimates each
//! window's speed from the forward transform its envelope spectrum computes anyway ([`WindowSpeeds`]): the drift
//! check then costs only the searches, and for a record of one window (the common 1 s request) the record's
//! estimate is that window's.

use num_complex::Complex64;
use serde::Serialize;

use super::error::{DiagnosisError, SpeedUnknown};
use super::warning::{Warning, WarningCode};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{
    estimate_shaft_speed, estimate_shaft_speed_from_rfft, estimate_speed_drift, SpeedDrift, SpeedError, SpeedEstimate,
    SpeedEstimatorValidParams, SpeedPrior, WindowSpeed,
};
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

/// The reading of the speed diagnosed at, and the warnings about it.
pub(super) struct ResolvedSpeed {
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

/// How a record's speed is searched: the range and the estimator's settings, for the whole record and each window.
#[derive(Debug, Clone)]
pub(super) struct SpeedSearch {
    prior: SpeedPrior,
    params: SpeedEstimatorValidParams,
}

impl SpeedSearch {
    /// The estimate of a stretch of `samples` samples from its one-sided DFT `rfft`.
    pub(super) fn estimate_from_rfft(
        &self,
        rfft: &[Complex64],
        samples: usize,
        sample_rate: SampleRate,
    ) -> Result<SpeedEstimate, SpeedError> {
        estimate_shaft_speed_from_rfft(rfft, samples, sample_rate, self.prior, &self.params)
    }
}

/// The speed estimates of the diagnosed windows, made from the transforms their envelope spectra computed
/// ([`SpeedSearch::estimate_from_rfft`]). The diagnosis hands them over when its windows are the record's own
/// windows at its acquired rate, cut as [`crate::dsp::estimate_speed_drift`] cuts them (whole windows from the
/// start, less those a dropout overlaps); otherwise the checks transform the record themselves.
#[derive(Debug)]
pub(super) struct WindowSpeeds {
    /// Each window's start and estimate; `None` for a window that cannot be searched.
    pub(super) windows: Vec<(f64, Option<SpeedEstimate>)>,
    /// Whether the one window is the whole record, so that its estimate is the record's.
    pub(super) whole_record: bool,
}

/// The speed decided before the windows are analysed, and the checks left for after.
pub(super) struct SpeedStart {
    pub(super) shaft: ShaftSpeed,
    source: SpeedSource,
    search: SpeedSearch,
    /// The record's estimate, made first when the speed is estimated. For a stated speed it is made after the
    /// windows, which may have computed its transform already (a record of one window).
    estimate: Option<SpeedEstimate>,
}

/// Decide the speed of `samples` (the record as acquired) from `input`: the stated one, else the record's estimate
/// when it is confident. See the module docs.
pub(super) fn start(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    input: SpeedInput,
) -> Result<SpeedStart, DiagnosisError> {
    let search = SpeedSearch { prior: search_range(model, input.range)?, params: SpeedEstimatorValidParams::default() };
    if let Some((shaft, source)) = input.stated {
        return Ok(SpeedStart { shaft, source, search, estimate: None });
    }
    let estimate = estimate_shaft_speed(samples, sample_rate, search.prior, &search.params)
        .map_err(|source| DiagnosisError::SpeedRequired { reason: SpeedUnknown::Unsearchable { source } })?;
    if !estimate.confident {
        let [low_rpm, high_rpm]: [f64; 2] = search.prior.into();
        let reason = SpeedUnknown::NotConfident { low_rpm, high_rpm, confidence: estimate.confidence };
        return Err(DiagnosisError::SpeedRequired { reason });
    }
    Ok(SpeedStart { shaft: estimate.speed, source: SpeedSource::Estimated, search, estimate: Some(estimate) })
}

impl SpeedStart {
    /// How the diagnosis' windows are searched when it hands their estimates back to [`Self::finish`].
    pub(super) fn search(&self) -> &SpeedSearch {
        &self.search
    }

    /// The reading and its warnings: `speed_mismatch` for a stated speed the record's estimate contradicts,
    /// `speed_varies` for a record whose windows' speeds drift. `windows` are the diagnosed windows' estimates when
    /// they are the drift check's windows (see [`WindowSpeeds`]).
    pub(super) fn finish(
        self,
        model: &ModelFile,
        samples: &[f64],
        sample_rate: SampleRate,
        window_s: f64,
        windows: Option<WindowSpeeds>,
    ) -> ResolvedSpeed {
        let SpeedStart { shaft, source, search, estimate } = self;
        let estimate = estimate.or_else(|| match &windows {
            Some(w) if w.whole_record => w.windows.first().and_then(|(_, e)| *e),
            _ => estimate_shaft_speed(samples, sample_rate, search.prior, &search.params).ok(),
        });
        let mut warnings: Vec<Warning> = Vec::new();
        if source != SpeedSource::Estimated {
            warnings.extend(estimate.as_ref().and_then(|e| mismatch_warning(model, shaft, e)));
        }
        let drift = match windows {
            Some(w) => shared_drift(window_s, w),
            None => estimate_speed_drift(samples, sample_rate, search.prior, &search.params, window_s).ok().flatten(),
        };
        warnings.extend(drift.and_then(|d| drift_warning(model, &d)));
        ResolvedSpeed { reading: reading(shaft, source, estimate.as_ref()), warnings }
    }
}

/// The drift over the diagnosed windows; none when one of them cannot be searched (as
/// [`crate::dsp::estimate_speed_drift`] has none).
fn shared_drift(window_s: f64, windows: WindowSpeeds) -> Option<SpeedDrift> {
    let speeds: Option<Vec<WindowSpeed>> =
        windows.windows.iter().map(|(start_s, e)| e.as_ref().map(|e| WindowSpeed::of(*start_s, e))).collect();
    SpeedDrift::from_windows(window_s, speeds?)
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
fn drift_warning(model: &ModelFile, drift: &SpeedDrift) -> Option<Warning> {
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
