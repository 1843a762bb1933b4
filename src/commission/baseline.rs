//! The commissioned machine's healthy baseline: fitted on the training parts of its healthy recordings (the
//! validation parts stay unseen), at the model's analysis rate, so the commissioned model answers with a verdict
//! (`abnormal` when a record leaves the healthy baseline and no fault class is confident).

use super::healthy::ReadHealthy;
use super::CommissionError;
use crate::baseline::{BaselineParams, HealthyBaseline, HealthyRecording};
use crate::domain::SampleRate;
use crate::dsp::resample;

/// The baseline of `read`'s training parts, brought to `rate_hz` (the model's rate) where they differ.
pub fn fit(read: &[ReadHealthy], rate_hz: f64) -> Result<HealthyBaseline, CommissionError> {
    let rate = SampleRate::new(rate_hz).map_err(|e| CommissionError::Internal { message: e.to_string() })?;
    let mut parts = Vec::with_capacity(read.len());
    for r in read {
        let training = &r.samples[..r.training_len];
        let samples = if r.rate.hz() == rate.hz() { training.to_vec() } else { resample(training, r.rate, rate)? };
        parts.push((r.source.name(), samples, r.shaft));
    }
    let recordings: Vec<HealthyRecording<'_>> = parts
        .iter()
        .map(|(name, samples, shaft)| HealthyRecording { name, samples, sample_rate: rate, shaft: *shaft })
        .collect();
    Ok(BaselineParams::default().check()?.fit(&recordings)?)
}
