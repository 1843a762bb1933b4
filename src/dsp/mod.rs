//! Signal processing: FFT plan cache, analytic signal, envelope spectrum in shaft orders, band selection.
//!
//! Conventions (the ones `../shared/golden` was computed with):
//! - analytic signal of the mean-removed record by an FFT of the record's own length (thesis eq. 53, no padding);
//! - envelope = |analytic|; envelope spectrum = one-sided magnitude of the FFT of the mean-removed envelope divided
//!   by the record length n, bins k = 0..=n/2 at k * fs / n Hz;
//! - normalised amplitude (eq. 59) = (X - min X) / max X.

use serde::{Deserialize, Serialize};

/// The band the record was demodulated in, when one was selected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemodulationBand {
    pub centre_hz: f64,
    pub bandwidth_hz: f64,
}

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
