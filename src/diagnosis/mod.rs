//! Diagnosing a record with a model: windows, spectra, per-window answers, the record's answer, and the warnings
//! a plant engineer needs to judge it. Pure and synchronous; the CLI and the HTTP service both call [`diagnose`].
//!
//! The record is cut into non-overlapping windows of the model's training window (or `window_s`); each window's
//! envelope spectrum, demodulated in the band the model was trained with (its metadata's `demodulation`), goes
//! through the model (every member of an ensemble; the window's scores are the members' mean); the record's scores are the mean of the windows' probabilities and its
//! label the most probable class. A record shorter than one window is diagnosed whole, with a warning, as long as
//! its spectrum still reaches the orders the model reads; otherwise it is an error.
//!
//! [`diagnose`] runs named steps, each a module of its own (they depend one way: a step uses only the steps and
//! types before it):
//! 0. `prepare::clean`, before anything reads the record: the acquisition's glitches
//!    ([`crate::dsp::find_glitches`]): isolated spikes removed (`spikes_removed`), clipping (`clipping`) and dropouts
//!    found, a record mostly glitch refused ([`DiagnosisError::MostlyGlitch`]); every step below sees the cleaned
//!    samples. Then `speed`: the shaft speed stated or, when none is, estimated within the model's training range
//!    widened by 10 % (or the caller's range) and used when confident. Its checks against the record's spectrum
//!    (`speed_mismatch`, `speed_varies`) run after step 3, from the windows' own transforms when the record is at
//!    the model's rate;
//! 1. `prepare`: the record brought to the model's rate;
//! 2. `plan`: the window length, the checks that the model's features fit the record, the windows; those that
//!    overlap a dropout left out (`dropout`; [`DiagnosisError::DropoutInEveryWindow`] when none is left);
//! 3. `window`: one window's spectrum, features and probabilities (every member's and their mean);
//! 4. `aggregate`: the windows gathered into the record's answer, with the `evidence` (characteristic lines and,
//!    on request, the mean spectrum or one window's, with every line feature for a picture's markers) and the members'
//!    `agreement` (the share of members whose own answer is the model's: 1 for a one-member model);
//! 5. `severity`: beside the windows, the record's vibration severity from the cleaned record at its own rate, when
//!    its unit is stated ([`DiagnoseOptions::severity`]); a warning says why there is none when it was asked for and
//!    failed.
//! 6. `verdict`: every window and the record scored against the model's healthy baseline
//!    ([`crate::baseline`]) and given a verdict: the label, or `abnormal` when the stretch left the healthy
//!    baseline and no fault class is confident ([`Verdict::of`]). A model without a baseline gives
//!    `"baseline": null`, the label as verdict and a `no_baseline` warning.
//!
//! A new check of the record is one more function in `prepare` adding to its warnings; a new figure per window is
//! one more field of the window's analysis and of [`WindowDiagnosis`]; a new figure per record is one more mean in
//! the aggregate and one more field of [`RecordDiagnosis`].

mod aggregate;
mod agreement;
mod bearing_check;
mod error;
mod evidence;
mod plan;
mod prepare;
mod severity;
mod speed;
mod verdict;
mod warning;
mod window;

use std::collections::BTreeMap;

use serde::Serialize;

pub use aggregate::WindowDiagnosis;
pub use bearing_check::{bearing_mismatch, bearings_differ, BEARING_ORDER_TOLERANCE};
pub use error::{DiagnosisError, SpeedUnknown};
pub use evidence::{
    Evidence, EvidenceScope, LineEvidence, LineFeatureEvidence, EVIDENCE_BACKGROUND_ORDERS, EVIDENCE_TOLERANCE,
    MAX_EVIDENCE_POINTS,
};
pub use plan::MIN_BINS_PER_BAND;
pub use speed::{speed_tolerance, SpeedInput, SpeedReading, SpeedSource, TRAINING_RANGE_WIDENING};
pub use warning::{Warning, WarningCode};

pub use crate::baseline::{BaselineScore, Verdict};
use crate::bearing::CharacteristicOrders;
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::model_file::ModelFile;
use crate::severity::{Severity, SeverityInputs};

/// Characteristic frequencies of the model's bearing at the record's speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CharacteristicFrequencies {
    pub hz: CharacteristicOrders,
    pub orders: CharacteristicOrders,
}

/// The answer for one record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordDiagnosis {
    pub label: FaultLabel,
    pub scores: BTreeMap<FaultLabel, f64>,
    /// The record against the model's healthy baseline (its windows' frames together); `null` without one.
    pub baseline: Option<BaselineScore>,
    /// The label, or `abnormal` ([`Verdict::of`]).
    pub verdict: Verdict,
    /// Share of the model's members whose own answer for the record is `label` (module `agreement`).
    pub agreement: f64,
    pub sample_rate_hz: f64,
    pub shaft_speed_rpm: f64,
    /// The speed diagnosed at, where it came from, and the speed the record's spectrum says.
    pub speed: SpeedReading,
    pub duration_s: f64,
    pub window_s: f64,
    pub characteristic_frequencies: CharacteristicFrequencies,
    pub windows: Vec<WindowDiagnosis>,
    pub warnings: Vec<Warning>,
    /// The bearing's characteristic lines in the record's envelope spectrum (empty when the record's band reaches
    /// none of them).
    pub lines: Vec<LineEvidence>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub evidence: Option<Evidence>,
    /// The record's vibration severity, when its unit was stated and it could be computed (else a warning).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub severity: Option<Severity>,
}

/// How to diagnose one record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiagnoseOptions {
    /// Window length; `None` for the model's training window.
    pub window_s: Option<f64>,
    /// The evidence spectrum to include (the mean over windows, or one window's); `None` for none.
    pub evidence: Option<EvidenceScope>,
    /// The record's unit and machine group, for its severity; without a unit there is none, and a warning.
    pub severity: SeverityInputs,
}

/// Diagnose `samples` with `model` at a stated speed `shaft` (checked against the record's spectrum). See the
/// module docs.
pub fn diagnose(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
    options: DiagnoseOptions,
) -> Result<RecordDiagnosis, DiagnosisError> {
    diagnose_with_speed(model, samples, sample_rate, SpeedInput::given(shaft), options)
}

/// Diagnose `samples` with `model` at the speed `speed` states, or the speed estimated from the record when it
/// states none. See the module docs.
pub fn diagnose_with_speed(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    speed: SpeedInput,
    options: DiagnoseOptions,
) -> Result<RecordDiagnosis, DiagnosisError> {
    let window_s = plan::window_length(model, options.window_s)?;
    let clean = prepare::clean(samples, sample_rate)?;
    let samples = clean.samples.as_slice();
    let speed = speed::start(model, samples, sample_rate, speed)?;
    let shaft = speed.shaft;
    let record = prepare::prepare(model, samples, sample_rate, clean.warnings.clone())?;
    let mut plan = plan::plan_windows(model, &record, shaft, window_s)?;
    let (ranges, dropout_warning) =
        prepare::windows_clear_of_dropouts(&clean, std::mem::take(&mut plan.ranges), record.sample_rate, window_s)?;
    plan.ranges = ranges;
    if let Some(EvidenceScope::Window(index)) = options.evidence {
        if index >= plan.ranges.len() {
            return Err(DiagnosisError::NoSuchWindow { index, windows: plan.ranges.len() });
        }
    }
    let (mut answer, window_speeds) = analyse_windows(model, &record, shaft, &plan, options.evidence, speed.search())?;
    let speed = speed.finish(model, samples, sample_rate, window_s, window_speeds);
    let judged = verdict::judge(
        model,
        &record.samples,
        record.sample_rate,
        shaft,
        &plan.ranges,
        &mut answer.windows,
        &answer.diagnosis,
    )?;
    let (severity, severity_warning) = match severity::record_severity(options.severity, samples, sample_rate) {
        Ok(severity) => (severity, None),
        Err(warning) => (None, Some(warning)),
    };

    let warnings = [
        record.rate_warnings.as_slice(),
        &plan.warnings,
        &prepare::training_range_warnings(model, record.sample_rate, shaft),
        &speed.warnings,
        &record.acquisition_warnings,
        dropout_warning.as_slice(),
        severity_warning.as_slice(),
        &judged.warnings,
    ]
    .concat();
    let bearing = model.metadata.bearing;
    Ok(RecordDiagnosis {
        label: answer.diagnosis.label,
        scores: answer.diagnosis.scores,
        baseline: judged.baseline,
        verdict: judged.verdict,
        agreement: answer.agreement,
        sample_rate_hz: record.sample_rate.hz(),
        shaft_speed_rpm: shaft.rpm(),
        speed: speed.reading,
        duration_s: record.duration_s(),
        window_s,
        characteristic_frequencies: CharacteristicFrequencies {
            hz: bearing.characteristic_frequencies_hz(shaft),
            orders: bearing.characteristic_orders(),
        },
        windows: answer.windows,
        warnings,
        lines: answer.lines,
        evidence: answer.evidence,
        severity,
    })
}

/// Every planned window through the model, gathered into the record's answer. When the windows are the record's
/// own at its acquired rate, each one's shaft speed is estimated on the way from its envelope spectrum's transform
/// and handed back for the speed checks (`speed::WindowSpeeds`), which then transform nothing again.
fn analyse_windows(
    model: &ModelFile,
    record: &prepare::PreparedRecord<'_>,
    shaft: ShaftSpeed,
    plan: &plan::WindowPlan,
    evidence: Option<EvidenceScope>,
    search: &speed::SpeedSearch,
) -> Result<(aggregate::RecordAnswer, Option<speed::WindowSpeeds>), DiagnosisError> {
    let (samples, rate) = (&record.samples, record.sample_rate);
    let mut analyser = window::WindowAnalyser::new(model, samples, rate, shaft, plan.window_s, plan.needed_order);
    let shared = record.at_acquired_rate();
    if shared {
        analyser = analyser.estimating_speed(search);
    }
    let mut aggregate = aggregate::RecordAggregate::new(model, plan.ranges.len(), evidence);
    for (index, range) in plan.ranges.iter().enumerate() {
        aggregate.add(analyser.analyse(index, range.clone())?);
    }
    let whole_record = matches!(plan.ranges.as_slice(), [only] if *only == (0..samples.len()));
    let speeds = shared.then(|| speed::WindowSpeeds { windows: analyser.into_speeds(), whole_record });
    Ok((aggregate.finish(shaft, plan.needed_order), speeds))
}
