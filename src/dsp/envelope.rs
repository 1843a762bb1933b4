//! Analytic signal, envelope and envelope spectrum (thesis eq. 53, 58, 59).
//!
//! The analytic signal is the one `scipy.signal.hilbert` returns: the DFT of the record at its own length `n` (no
//! padding), weighted by eq. 53 (bin 0 and, for even `n`, bin `n/2` by 1; bins `1..(n+1)/2` by 2; the rest by 0),
//! inverse transformed. Its real part is the record itself, so only its imaginary part, the Hilbert transform, is
//! computed: the spectrum `-i sgn(k) X[k]` (zero at bin 0 and at the even-length Nyquist bin) goes through one inverse
//! *real* FFT. That is the same eq. 53 result at half the cost of the complex inverse transform of length `n`.
//!
//! A band-pass is applied in the frequency domain while building the analytic signal: the bins whose frequency
//! `k fs / n` lies outside `[low_hz, high_hz]` (edges included) are set to zero, then both the band-passed record and
//! its Hilbert transform come out of inverse real FFTs. That is an exact (brick-wall, zero-phase, circular) filter of
//! the record as the DFT sees it, at no cost beyond the transforms the envelope needs anyway.
//!
//! The envelope spectrum is `|rfft(env - mean(env))| / n` for bins `0..=n/2` (`fs / n` Hz apart; divide by the shaft
//! frequency for orders, eq. 58), and its normalised amplitude is eq. 59, `(X - min X) / max X`.
//!
//! An [`EnvelopeWorkspace`] keeps the plans and buffers of the last length it saw; reuse one per thread to make repeated
//! envelope spectra of equal-length records allocation-free apart from the returned vectors.

use std::fmt;
use std::ops::RangeInclusive;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::kurtogram::{KurtogramParams, KurtogramPeak};
use super::plan::{FftPlanCache, RealForward, RealInverse};
use super::{DemodulationBand, DspError, EnvelopeSpectrum};
use crate::domain::{SampleRate, ShaftSpeed};

/// Fewest samples an envelope spectrum is computed from: below that the spectrum has at most 8 bins, which resolves
/// no bearing frequency and means the record was cut wrongly.
pub const MIN_RECORD_SAMPLES: usize = 16;

/// Which part of the record's spectrum is demodulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BandSelection {
    /// The whole band, 0 Hz to Nyquist (the thesis' choice on Paderborn).
    #[default]
    WholeBand,
    /// Keep only the bins whose frequency is in `[low_hz, high_hz]`, with `0 < low_hz < high_hz < Nyquist`.
    BandPass { low_hz: f64, high_hz: f64 },
    /// The band of highest spectral kurtosis found by the fast kurtogram.
    Auto(KurtogramParams),
}

/// Envelope spectrum of `samples` (mean removed first) with the given band selection. See the module docs.
///
/// Uses a fresh [`EnvelopeWorkspace`] (plans come from the global cache); keep a workspace per thread instead when
/// computing many spectra.
pub fn envelope_spectrum(
    samples: &[f64],
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
    band: &BandSelection,
) -> Result<EnvelopeSpectrum, DspError> {
    EnvelopeWorkspace::new().envelope_spectrum(samples, sample_rate, shaft, band)
}

/// Analytic signal of `samples` as given (no mean removal), equal to `scipy.signal.hilbert(samples)`.
pub fn analytic_signal(samples: &[f64]) -> Result<Vec<Complex64>, DspError> {
    EnvelopeWorkspace::new().analytic_signal(samples)
}

/// Envelope `|analytic_signal(samples)|` of `samples` as given (no mean removal).
pub fn envelope(samples: &[f64]) -> Result<Vec<f64>, DspError> {
    EnvelopeWorkspace::new().envelope(samples)
}

/// Plans and scratch buffers for one record length, reused while the length stays the same.
pub struct EnvelopeWorkspace {
    len: usize,
    plans: Option<(RealForward, RealInverse)>,
    /// Length `n`: the transform input, then the Hilbert transform, then the envelope.
    real: Vec<f64>,
    /// Length `n`, band-pass only: the band-passed record.
    band_real: Vec<f64>,
    /// Length `n / 2 + 1`.
    spectrum: Vec<Complex64>,
    /// Length `n / 2 + 1`, band-pass only: a copy the inverse transform may destroy.
    band_spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl fmt::Debug for EnvelopeWorkspace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EnvelopeWorkspace").field("len", &self.len).finish_non_exhaustive()
    }
}

impl Default for EnvelopeWorkspace {
    fn default() -> Self {
        Self::new()
    }
}

/// Where the real part of the analytic signal comes from.
#[derive(Clone, Copy)]
enum RealPart {
    /// The record itself minus `offset` (whole band: the real part of eq. 53 is the input).
    Input { offset: f64 },
    /// The inverse transform of the band-passed spectrum, in `band_real`.
    BandPassed,
}

impl EnvelopeWorkspace {
    /// An empty workspace; buffers are sized on first use.
    pub fn new() -> Self {
        Self {
            len: 0,
            plans: None,
            real: Vec::new(),
            band_real: Vec::new(),
            spectrum: Vec::new(),
            band_spectrum: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Length of the buffers currently held (0 before first use).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn prepare(&mut self, n: usize) -> (RealForward, RealInverse) {
        if self.len != n || self.plans.is_none() {
            let cache = FftPlanCache::global();
            let forward = cache.real_forward(n);
            let inverse = cache.real_inverse(n);
            let scratch_len = forward.get_scratch_len().max(inverse.get_scratch_len());
            self.real.resize(n, 0.0);
            self.spectrum.resize(n / 2 + 1, Complex64::new(0.0, 0.0));
            self.scratch.resize(scratch_len, Complex64::new(0.0, 0.0));
            self.band_real.clear();
            self.band_spectrum.clear();
            self.plans = Some((forward, inverse));
            self.len = n;
        }
        match &self.plans {
            Some((forward, inverse)) => (forward.clone(), inverse.clone()),
            None => unreachable!("plans were set just above"),
        }
    }

    /// Analytic signal of `samples` as given; see [`analytic_signal`].
    pub fn analytic_signal(&mut self, samples: &[f64]) -> Result<Vec<Complex64>, DspError> {
        check_finite(samples)?;
        let n = samples.len();
        self.real_part_and_hilbert(samples, 0.0, None)?;
        let scale = 1.0 / n as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| Complex64::new(x, h * scale)).collect())
    }

    /// Envelope of `samples` as given; see [`envelope`].
    pub fn envelope(&mut self, samples: &[f64]) -> Result<Vec<f64>, DspError> {
        check_finite(samples)?;
        self.real_part_and_hilbert(samples, 0.0, None)?;
        let scale = 1.0 / samples.len() as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| x.hypot(h * scale)).collect())
    }

    /// Envelope spectrum of `samples`; see [`envelope_spectrum`].
    pub fn envelope_spectrum(
        &mut self,
        samples: &[f64],
        sample_rate: SampleRate,
        shaft: ShaftSpeed,
        band: &BandSelection,
    ) -> Result<EnvelopeSpectrum, DspError> {
        check_record(samples)?;
        let n = samples.len();
        let bin_hz = sample_rate.hz() / n as f64;
        let (bins, demodulation) = match *band {
            BandSelection::WholeBand => (None, None),
            BandSelection::BandPass { low_hz, high_hz } => {
                check_band(low_hz, high_hz, sample_rate)?;
                let bins = band_bins(low_hz, high_hz, n, bin_hz)?;
                let band = DemodulationBand {
                    centre_hz: (low_hz + high_hz) / 2.0,
                    bandwidth_hz: high_hz - low_hz,
                    kurtogram: None,
                };
                (Some(bins), Some(band))
            }
            BandSelection::Auto(params) => {
                let kurtogram = params.check()?.run(samples, sample_rate)?;
                let best = kurtogram.best;
                let bins = band_bins(best.low_hz(), best.high_hz(), n, bin_hz)?;
                let band = DemodulationBand {
                    centre_hz: best.centre_hz,
                    bandwidth_hz: best.bandwidth_hz,
                    kurtogram: Some(KurtogramPeak { level: best.level, kurtosis: best.kurtosis }),
                };
                (Some(bins), Some(band))
            }
        };

        let mean = mean(samples);
        let real_part = self.real_part_and_hilbert(samples, mean, bins)?;
        let (forward, _) = self.prepare(n);
        let scale = 1.0 / n as f64;

        // Envelope into `real`, in place over the Hilbert transform it is made from.
        let mut envelope_sum = 0.0;
        match real_part {
            RealPart::Input { offset } => {
                for (h, &x) in self.real.iter_mut().zip(samples) {
                    *h = (x - offset).hypot(*h * scale);
                    envelope_sum += *h;
                }
            }
            RealPart::BandPassed => {
                for (h, &x) in self.real.iter_mut().zip(&self.band_real) {
                    *h = x.hypot(*h) * scale;
                    envelope_sum += *h;
                }
            }
        }
        let envelope_mean = envelope_sum / n as f64;
        self.real.iter_mut().for_each(|e| *e -= envelope_mean);
        forward.process_with_scratch(&mut self.real, &mut self.spectrum, &mut self.scratch).map_err(fft_error)?;

        let mut amplitude = Vec::with_capacity(self.spectrum.len());
        let (mut min, mut max) = (f64::INFINITY, 0.0_f64);
        for bin in &self.spectrum {
            let a = bin.norm() * scale;
            min = min.min(a);
            max = max.max(a);
            amplitude.push(a);
        }
        if max == 0.0 {
            return Err(DspError::FlatEnvelope);
        }
        let normalised = amplitude.iter().map(|&a| (a - min) / max).collect();
        Ok(EnvelopeSpectrum {
            frequency_step_hz: bin_hz,
            shaft_hz: shaft.hz(),
            amplitude,
            normalised,
            band: demodulation,
        })
    }

    /// Leaves `n` times the Hilbert transform of `samples - offset` (band-passed to `bins` if given) in `self.real`,
    /// and, for a band-pass, `n` times the band-passed record in `self.band_real`. Says where the real part is.
    fn real_part_and_hilbert(
        &mut self,
        samples: &[f64],
        offset: f64,
        bins: Option<RangeInclusive<usize>>,
    ) -> Result<RealPart, DspError> {
        let n = samples.len();
        let (forward, inverse) = self.prepare(n);
        for (r, &x) in self.real.iter_mut().zip(samples) {
            *r = x - offset;
        }
        forward.process_with_scratch(&mut self.real, &mut self.spectrum, &mut self.scratch).map_err(fft_error)?;

        let real_part = match bins {
            None => RealPart::Input { offset },
            Some(bins) => {
                for (k, bin) in self.spectrum.iter_mut().enumerate() {
                    if !bins.contains(&k) {
                        *bin = Complex64::new(0.0, 0.0);
                    }
                }
                self.band_spectrum.clear();
                self.band_spectrum.extend_from_slice(&self.spectrum);
                self.band_real.resize(n, 0.0);
                clear_edge_imaginary(&mut self.band_spectrum, n);
                inverse
                    .process_with_scratch(&mut self.band_spectrum, &mut self.band_real, &mut self.scratch)
                    .map_err(fft_error)?;
                RealPart::BandPassed
            }
        };

        // -i sgn(k) X[k]: the Hilbert transform's spectrum. Bin 0 and the even-length Nyquist bin have weight 1 in
        // eq. 53, i.e. they belong to the real part only.
        for bin in self.spectrum.iter_mut() {
            *bin = Complex64::new(bin.im, -bin.re);
        }
        self.spectrum[0] = Complex64::new(0.0, 0.0);
        if n % 2 == 0 {
            self.spectrum[n / 2] = Complex64::new(0.0, 0.0);
        }
        inverse.process_with_scratch(&mut self.spectrum, &mut self.real, &mut self.scratch).map_err(fft_error)?;
        Ok(real_part)
    }
}

/// The forward real FFT returns bin 0 (and the even-length Nyquist bin) with an imaginary part that is zero up to
/// rounding at most; the inverse real FFT insists on exact zeros there.
fn clear_edge_imaginary(spectrum: &mut [Complex64], n: usize) {
    spectrum[0].im = 0.0;
    if n % 2 == 0 {
        spectrum[n / 2].im = 0.0;
    }
}

fn fft_error(err: realfft::FftError) -> DspError {
    DspError::Fft { detail: err.to_string() }
}

fn mean(samples: &[f64]) -> f64 {
    samples.iter().sum::<f64>() / samples.len() as f64
}

fn check_finite(samples: &[f64]) -> Result<(), DspError> {
    if samples.is_empty() {
        return Err(DspError::EmptyRecord);
    }
    match samples.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(DspError::NonFiniteSample { index, value: samples[index] }),
        None => Ok(()),
    }
}

/// A record an envelope spectrum can be made of: long enough, finite, not constant.
pub(crate) fn check_record(samples: &[f64]) -> Result<(), DspError> {
    check_finite(samples)?;
    if samples.len() < MIN_RECORD_SAMPLES {
        return Err(DspError::TooFewSamples { samples: samples.len(), min_samples: MIN_RECORD_SAMPLES });
    }
    let first = samples[0];
    if samples.iter().all(|&x| x == first) {
        return Err(DspError::ConstantRecord { value: first });
    }
    Ok(())
}

fn check_band(low_hz: f64, high_hz: f64, sample_rate: SampleRate) -> Result<(), DspError> {
    let nyquist_hz = sample_rate.nyquist_hz();
    let inside = |f: f64| f.is_finite() && f > 0.0 && f < nyquist_hz;
    if !inside(low_hz) || !inside(high_hz) {
        return Err(DspError::BandOutsideNyquist { low_hz, high_hz, nyquist_hz });
    }
    if low_hz >= high_hz {
        return Err(DspError::BandInverted { low_hz, high_hz });
    }
    Ok(())
}

/// Bins `k` in `0..=n/2` with `low_hz <= k * bin_hz <= high_hz`.
fn band_bins(low_hz: f64, high_hz: f64, n: usize, bin_hz: f64) -> Result<RangeInclusive<usize>, DspError> {
    let last = n / 2;
    // Start from the rounded quotient and step to the exact edge, so `k * bin_hz` (the frequency the spectrum reports)
    // decides membership rather than the rounding of a division.
    let mut lo = ((low_hz / bin_hz).ceil().max(0.0) as usize).min(last + 1);
    while lo > 0 && (lo - 1) as f64 * bin_hz >= low_hz {
        lo -= 1;
    }
    while lo <= last && (lo as f64) * bin_hz < low_hz {
        lo += 1;
    }
    let mut hi = ((high_hz / bin_hz).floor().max(0.0) as usize).min(last);
    while hi < last && (hi + 1) as f64 * bin_hz <= high_hz {
        hi += 1;
    }
    while hi > 0 && (hi as f64) * bin_hz > high_hz {
        hi -= 1;
    }
    if lo > hi || lo > last || (hi as f64) * bin_hz > high_hz {
        return Err(DspError::BandNarrowerThanBin { low_hz, high_hz, bin_hz });
    }
    Ok(lo..=hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;

    /// The textbook O(n^2) DFT, the reference every fast path is held to.
    fn naive_dft(x: &[Complex64], inverse: bool) -> Vec<Complex64> {
        let n = x.len();
        let sign = if inverse { 1.0 } else { -1.0 };
        (0..n)
            .map(|k| {
                let sum: Complex64 = x
                    .iter()
                    .enumerate()
                    .map(|(t, &v)| v * Complex64::from_polar(1.0, sign * TAU * ((k * t) % n) as f64 / n as f64))
                    .sum();
                if inverse {
                    sum / n as f64
                } else {
                    sum
                }
            })
            .collect()
    }

    /// Eq. 53 done the slow way: DFT, weight, inverse DFT.
    fn naive_analytic(x: &[f64]) -> Vec<Complex64> {
        let n = x.len();
        let spectrum = naive_dft(&x.iter().map(|&v| Complex64::new(v, 0.0)).collect::<Vec<_>>(), false);
        let weighted: Vec<Complex64> = spectrum
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let w = if k == 0 || (n % 2 == 0 && k == n / 2) {
                    1.0
                } else if k < n.div_ceil(2) {
                    2.0
                } else {
                    0.0
                };
                v * w
            })
            .collect();
        naive_dft(&weighted, true)
    }

    fn seeded_record(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.random_range(-1.0..1.0) + 0.3).collect()
    }

    #[test]
    fn analytic_signal_matches_naive_eq53_for_small_lengths() {
        for n in 1..=40 {
            let x = seeded_record(n, n as u64);
            let fast = analytic_signal(&x).unwrap();
            let slow = naive_analytic(&x);
            if let Some(i) = (0..n).find(|&i| (fast[i] - slow[i]).norm() > 1e-12) {
                panic!("n = {n}: first difference at index {i}: fast {} vs naive {}", fast[i], slow[i]);
            }
        }
    }

    #[test]
    fn band_bins_follow_the_reported_frequencies() {
        // n = 100 at 1000 Hz: bins 10 Hz apart, up to bin 50 (500 Hz).
        assert_eq!(band_bins(100.0, 200.0, 100, 10.0).unwrap(), 10..=20);
        assert_eq!(band_bins(101.0, 199.0, 100, 10.0).unwrap(), 11..=19);
        assert_eq!(band_bins(0.5, 499.0, 100, 10.0).unwrap(), 1..=49);
        assert!(matches!(band_bins(101.0, 109.0, 100, 10.0), Err(DspError::BandNarrowerThanBin { .. })));
    }

    #[test]
    fn record_errors_are_typed() {
        assert_eq!(check_record(&[]), Err(DspError::EmptyRecord));
        assert_eq!(check_record(&[1.0; 5]), Err(DspError::TooFewSamples { samples: 5, min_samples: 16 }));
        let mut x = seeded_record(32, 1);
        x[7] = f64::NAN;
        x[9] = f64::INFINITY;
        assert!(matches!(check_record(&x), Err(DspError::NonFiniteSample { index: 7, .. })));
        assert_eq!(check_record(&[2.5; 32]), Err(DspError::ConstantRecord { value: 2.5 }));
        let rate = SampleRate::new(1000.0).unwrap();
        assert!(matches!(check_band(0.0, 100.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert!(matches!(check_band(10.0, 500.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert!(matches!(check_band(f64::NAN, 100.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert_eq!(check_band(200.0, 100.0, rate), Err(DspError::BandInverted { low_hz: 200.0, high_hz: 100.0 }));
        assert_eq!(check_band(100.0, 100.0, rate), Err(DspError::BandInverted { low_hz: 100.0, high_hz: 100.0 }));
    }

    #[test]
    fn workspace_switches_lengths() {
        let mut workspace = EnvelopeWorkspace::new();
        for n in [64, 63, 64, 1009] {
            let x = seeded_record(n, 7);
            let reused = workspace.envelope(&x).unwrap();
            let fresh = envelope(&x).unwrap();
            assert_eq!(reused, fresh, "n = {n}");
            assert_eq!(workspace.len(), n);
        }
    }
}
