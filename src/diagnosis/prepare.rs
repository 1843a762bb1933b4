//! Step 1, the record as the model must see it: the acquisition checked (clipping, silence) on the record as
//! acquired, then a record faster than the model's rate brought to that rate; and the operating point checked
//! against the model's training ranges.

use std::borrow::Cow;

use super::error::DiagnosisError;
use super::warning::{Warning, WarningCode};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::model_file::ModelFile;

/// A record ready to be cut into windows, with what its preparation found.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PreparedRecord<'a> {
    /// The samples analysed: the record as given, or resampled to the model's rate.
    pub(super) samples: Cow<'a, [f64]>,
    pub(super) sample_rate: SampleRate,
    /// About the rate (the resampling); listed first in the answer.
    pub(super) rate_warnings: Vec<Warning>,
    /// About the acquisition (clipping, silence); listed last in the answer.
    pub(super) acquisition_warnings: Vec<Warning>,
}

impl PreparedRecord<'_> {
    pub(super) fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate.hz()
    }
}

/// Check the acquisition and bring the record to the model's rate.
pub(super) fn prepare<'a>(
    model: &ModelFile,
    samples: &'a [f64],
    sample_rate: SampleRate,
) -> Result<PreparedRecord<'a>, DiagnosisError> {
    // Clipping shows as flat tops in the record as acquired; low-passing it for the model would round them off.
    let acquisition_warnings = clipping_warning(samples).into_iter().collect();
    // A record sampled faster than the model's analysis rate is brought to that rate the way training and
    // `spall evaluate` bring theirs (band-limited, by any ratio), so the envelope covers the band the model learnt.
    let Some(rate) = analysis_rate(model, sample_rate) else {
        let samples = Cow::Borrowed(samples);
        return Ok(PreparedRecord { samples, sample_rate, rate_warnings: Vec::new(), acquisition_warnings });
    };
    let resampled = crate::dsp::resample(samples, sample_rate, rate).map_err(|source| DiagnosisError::Resampling {
        from_hz: sample_rate.hz(),
        to_hz: rate.hz(),
        source,
    })?;
    let decimated = Warning::new(
        WarningCode::Decimated,
        format!(
            "the record was low-passed and resampled from {} Hz to the model's {} Hz (factor {:.4})",
            sample_rate.hz(),
            rate.hz(),
            sample_rate.hz() / rate.hz()
        ),
    );
    Ok(PreparedRecord {
        samples: Cow::Owned(resampled),
        sample_rate: rate,
        rate_warnings: vec![decimated],
        acquisition_warnings,
    })
}

/// The single rate the model was trained at, when `rate` is above it.
fn analysis_rate(model: &ModelFile, rate: SampleRate) -> Option<SampleRate> {
    let range = model.metadata.training.sample_rate_hz_range;
    let [lo, hi] = range.hz();
    if (hi - lo).abs() > 1e-9 * hi {
        return None;
    }
    Some(range.low()).filter(|&trained| crate::dsp::is_faster(rate, trained))
}

/// Warnings when the record's speed or rate lies outside what the model was trained on (10 % margin on speed).
pub(super) fn training_range_warnings(model: &ModelFile, sample_rate: SampleRate, shaft: ShaftSpeed) -> Vec<Warning> {
    let t = &model.metadata.training;
    let mut warnings = Vec::new();
    let [lo, hi] = t.shaft_speed_rpm_range.rpm();
    let rpm = shaft.rpm();
    if rpm < lo * 0.9 || rpm > hi * 1.1 {
        warnings.push(Warning::new(
            WarningCode::SpeedOutsideTraining,
            format!(
                "shaft speed {rpm:.0} rpm is outside the {lo:.0}-{hi:.0} rpm the model was trained on; the features \
                 are in shaft orders, but speed-dependent dynamics (resonances, slip) may differ"
            ),
        ));
    }
    let [lo, hi] = t.sample_rate_hz_range.hz();
    let fs = sample_rate.hz();
    if fs < lo * 0.999 || fs > hi * 1.001 {
        warnings.push(Warning::new(
            WarningCode::SampleRateOutsideTraining,
            format!(
                "sample rate {fs} Hz differs from the {lo}-{hi} Hz the model was trained on; the envelope then \
                 contains a different band of the machine's resonances"
            ),
        ));
    }
    warnings
}

/// A record whose extreme value repeats many times was clipped by the acquisition (an overloaded input range).
fn clipping_warning(samples: &[f64]) -> Option<Warning> {
    let peak = samples.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak == 0.0 {
        return Some(Warning::new(WarningCode::Silent, "the record is all zeros"));
    }
    let at_peak = samples.iter().filter(|v| v.abs() >= peak * (1.0 - 1e-9)).count();
    // Continuous vibration touches its exact maximum once or twice; a flat top of many samples is clipping.
    let threshold = (samples.len() / 10_000).max(4);
    (at_peak >= threshold).then(|| {
        Warning::new(
            WarningCode::Clipping,
            format!(
                "{at_peak} samples sit at the record's extreme value {peak}: the signal looks clipped, which adds \
                 false impulses to the envelope"
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_is_seen_only_on_flat_tops() {
        let clean: Vec<f64> = (0..12_000).map(|i| (i as f64 * 0.37).sin()).collect();
        assert!(clipping_warning(&clean).is_none());
        let clipped: Vec<f64> = clean.iter().map(|v| v.clamp(-0.8, 0.8)).collect();
        assert_eq!(clipping_warning(&clipped).unwrap().code, WarningCode::Clipping);
        assert_eq!(clipping_warning(&[0.0; 100]).unwrap().code, WarningCode::Silent);
    }
}
