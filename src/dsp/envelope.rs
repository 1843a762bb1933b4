//! The envelope spectrum (thesis eq. 58, 59) of a record, demodulated in a selected band.
//!
//! The envelope spectrum is `|rfft(env - mean(env))| / n` for bins `0..=n/2` (`fs / n` Hz apart; divide by the shaft
//! frequency for orders, eq. 58), with `env` the envelope of the mean-removed record (band-passed first when a band
//! is selected), and its normalised amplitude is eq. 59, `(X - min X) / max X`.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::analytic::{with_thread_workspace, EnvelopeWorkspace};
use super::band::{BandSelection, DemodulationBand};
use super::error::DspError;
use super::record::{check_record, min_max};
use crate::domain::{SampleRate, ShaftSpeed};

/// One-sided envelope spectrum of a record, on a uniform frequency grid starting at 0 Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeSpectrum {
    /// Spacing of the bins, fs / n.
    pub frequency_step_hz: f64,
    /// Shaft speed the order axis refers to.
    pub shaft_hz: f64,
    /// |FFT(envelope - mean)| / n for bins 0..=n/2.
    pub amplitude: Vec<f64>,
    /// (amplitude - min) / max, thesis eq. 59.
    pub normalised: Vec<f64>,
    /// The demodulation band, `None` for the whole band.
    pub band: Option<DemodulationBand>,
}

impl EnvelopeSpectrum {
    /// Spacing of the bins in shaft orders.
    pub fn order_step(&self) -> f64 {
        self.frequency_step_hz / self.shaft_hz
    }

    pub fn frequency_hz(&self, bin: usize) -> f64 {
        bin as f64 * self.frequency_step_hz
    }

    pub fn order(&self, bin: usize) -> f64 {
        bin as f64 * self.order_step()
    }

    /// The highest order the spectrum reaches (its last bin).
    pub fn max_order(&self) -> f64 {
        self.order(self.amplitude.len().saturating_sub(1))
    }
}

/// Envelope spectrum of `samples` (mean removed first) with the given band selection. See the module docs.
///
/// Runs on this thread's [`EnvelopeWorkspace`] (see [`with_thread_workspace`]).
pub fn envelope_spectrum(
    samples: &[f64],
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
    band: &BandSelection,
) -> Result<EnvelopeSpectrum, DspError> {
    with_thread_workspace(samples.len(), |workspace| workspace.envelope_spectrum(samples, sample_rate, shaft, band))
}

impl EnvelopeWorkspace {
    /// Envelope spectrum of `samples`; see [`envelope_spectrum`].
    pub fn envelope_spectrum(
        &mut self,
        samples: &[f64],
        sample_rate: SampleRate,
        shaft: ShaftSpeed,
        band: &BandSelection,
    ) -> Result<EnvelopeSpectrum, DspError> {
        self.envelope_spectrum_with_transform(samples, sample_rate, shaft, band, &mut |_| {})
    }

    /// [`Self::envelope_spectrum`], handing `on_transform` the record's one-sided DFT on the way (`n / 2 + 1` bins
    /// of the mean-removed record divided by a power of two, before any band-pass): the input of
    /// [`super::estimate_shaft_speed_from_rfft`], so a caller that wants the record's speed and its envelope
    /// spectrum pays for one forward transform, not two. It is not called when the record is refused first.
    pub fn envelope_spectrum_with_transform(
        &mut self,
        samples: &[f64],
        sample_rate: SampleRate,
        shaft: ShaftSpeed,
        band: &BandSelection,
        on_transform: &mut dyn FnMut(&[Complex64]),
    ) -> Result<EnvelopeSpectrum, DspError> {
        let scan = check_record(samples)?;
        let selected = band.select(samples, sample_rate)?;
        let (bins, demodulation) = match selected {
            Some(selected) => (Some(selected.bins), Some(selected.band)),
            None => (None, None),
        };
        let amplitude = self.envelope_amplitude(samples, &scan, bins, on_transform)?;
        let (min, max) = min_max(&amplitude);
        if max == 0.0 {
            return Err(DspError::FlatEnvelope);
        }
        let normalised = amplitude.iter().map(|&a| (a - min) / max).collect();
        Ok(EnvelopeSpectrum {
            frequency_step_hz: sample_rate.hz() / samples.len() as f64,
            shaft_hz: shaft.hz(),
            amplitude,
            normalised,
            band: demodulation,
        })
    }
}
