//! Step 5, the verdict: every window and the record scored against the model's healthy baseline (shape deviation
//! and, apart, level deviation) and given a [`Verdict`] by [`Verdict::of`]; the warnings that say what the
//! verdict rests on (no baseline, a rate or speed the baseline never saw).

use std::ops::Range;

use super::aggregate::WindowDiagnosis;
use super::error::DiagnosisError;
use super::warning::{Warning, WarningCode};
use crate::baseline::{BaselineScore, DeviationSum, HealthyBaseline, Verdict};
use crate::classifier::Diagnosis;
use crate::domain::{SampleRate, ShaftSpeed};
use crate::model_file::ModelFile;

/// The record's baseline score and verdict, with the warnings about them.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RecordVerdict {
    pub(super) baseline: Option<BaselineScore>,
    pub(super) verdict: Verdict,
    pub(super) warnings: Vec<Warning>,
}

/// Score the windows (`ranges` of `samples`) against the model's baseline, fill in each window's baseline and
/// verdict, and give the record's from the sum of its windows' frames and its own `diagnosis`.
pub(super) fn judge(
    model: &ModelFile,
    samples: &[f64],
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
    ranges: &[Range<usize>],
    windows: &mut [WindowDiagnosis],
    diagnosis: &Diagnosis,
) -> Result<RecordVerdict, DiagnosisError> {
    let (baseline, mut warnings) = usable_baseline(model, sample_rate, shaft);
    let mut record = DeviationSum::default();
    for (window, range) in windows.iter_mut().zip(ranges) {
        let score = match baseline {
            Some(b) => {
                let sum =
                    b.sum(&samples[range.clone()], sample_rate).map_err(|source| DiagnosisError::Signal { source })?;
                record.add(&sum);
                b.score(&sum)
            }
            None => None,
        };
        let probability = window.scores.get(&window.label).copied().unwrap_or(0.0);
        window.verdict = Verdict::of(window.label, probability, score.as_ref().map(|s| s.abnormal));
        window.baseline = score;
    }
    let score = baseline.and_then(|b| b.score(&record));
    if baseline.is_some() && score.is_none() {
        warnings.push(Warning::new(
            WarningCode::NoBaseline,
            "no frame of the record carries signal: the baseline cannot score it and the verdict is the model's label",
        ));
    }
    let verdict = Verdict::of(diagnosis.label, diagnosis.score(diagnosis.label), score.as_ref().map(|s| s.abnormal));
    Ok(RecordVerdict { baseline: score, verdict, warnings })
}

/// The model's baseline when it can score a record at this rate, and what to warn about it.
fn usable_baseline(model: &ModelFile, rate: SampleRate, shaft: ShaftSpeed) -> (Option<&HealthyBaseline>, Vec<Warning>) {
    let Some(baseline) = &model.metadata.baseline else {
        let warning = Warning::new(
            WarningCode::NoBaseline,
            "the model carries no healthy baseline: the verdict is the model's label, and a record unlike both the \
             healthy and the fault training data cannot be told apart from healthy",
        );
        return (None, vec![warning]);
    };
    if !baseline.fits_rate(rate) {
        let warning = Warning::new(
            WarningCode::NoBaseline,
            format!(
                "the record is analysed at {} Hz but the model's healthy baseline was fitted at {} Hz: its band \
                 features do not compare, so the record is not scored against it and the verdict is the model's label",
                rate.hz(),
                baseline.sample_rate_hz
            ),
        );
        return (None, vec![warning]);
    }
    let mut warnings = Vec::new();
    if !baseline.covers_speed(shaft) {
        let [lo, hi] = baseline.shaft_speed_rpm_range;
        warnings.push(Warning::new(
            WarningCode::SpeedOutsideBaseline,
            format!(
                "shaft speed {:.0} rpm is outside the {lo:.0}-{hi:.0} rpm of the healthy recordings behind the \
                 baseline: a healthy machine's vibration changes shape with speed, so `abnormal` may only mean \
                 \"another speed\"",
                shaft.rpm()
            ),
        ));
    }
    (Some(baseline), warnings)
}
