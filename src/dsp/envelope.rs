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
//! Every record is first divided by a power of two near its largest magnitude and the results multiplied back: that
//! is exact (only exponents change), and it lets magnitudes be plain `sqrt(re^2 + im^2)` (much faster than `hypot`)
//! for any finite record, whatever its units.
//!
//! An [`EnvelopeWorkspace`] keeps the plans and buffers of the last length it saw; reuse one per thread to make repeated
//! envelope spectra of equal-length records allocation-free apart from the returned vectors.

use std::cell::RefCell;
use std::fmt;
use std::ops::RangeInclusive;
use std::sync::Arc;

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
    /// The band of highest spectral kurtosis found by the fast kurtogram, applied as a band-pass between its nominal
    /// edges `centre ± bandwidth / 2` (which may reach 0 Hz or Nyquist).
    Auto(KurtogramParams),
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

/// Analytic signal of `samples` as given (no mean removal), equal to `scipy.signal.hilbert(samples)`.
pub fn analytic_signal(samples: &[f64]) -> Result<Vec<Complex64>, DspError> {
    with_thread_workspace(samples.len(), |workspace| workspace.analytic_signal(samples))
}

/// Envelope `|analytic_signal(samples)|` of `samples` as given (no mean removal).
pub fn envelope(samples: &[f64]) -> Result<Vec<f64>, DspError> {
    with_thread_workspace(samples.len(), |workspace| workspace.envelope(samples))
}

/// Longest record whose buffers the per-thread workspace keeps between calls (about 40 bytes a sample, so 40 MiB);
/// longer records get a workspace of their own that is freed on return.
pub const THREAD_WORKSPACE_MAX_SAMPLES: usize = 1 << 20;

thread_local! {
    static THREAD_WORKSPACE: RefCell<EnvelopeWorkspace> = RefCell::new(EnvelopeWorkspace::new());
}

/// Runs `f` on this thread's workspace, so repeated calls on records of one length reuse plans and buffers instead
/// of allocating and zeroing them each time (that costs about as much as one of the FFTs). Records longer than
/// [`THREAD_WORKSPACE_MAX_SAMPLES`], and nested calls, get a fresh workspace.
pub fn with_thread_workspace<T>(samples: usize, f: impl FnOnce(&mut EnvelopeWorkspace) -> T) -> T {
    if samples > THREAD_WORKSPACE_MAX_SAMPLES {
        return f(&mut EnvelopeWorkspace::new());
    }
    THREAD_WORKSPACE.with(|cell| match cell.try_borrow_mut() {
        Ok(mut workspace) => f(&mut workspace),
        Err(_) => f(&mut EnvelopeWorkspace::new()),
    })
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
        if let Some((forward, inverse)) = &self.plans {
            if self.len == n {
                return (Arc::clone(forward), Arc::clone(inverse));
            }
        }
        let cache = FftPlanCache::global();
        let forward = cache.real_forward(n);
        let inverse = cache.real_inverse(n);
        let scratch_len = forward.get_scratch_len().max(inverse.get_scratch_len());
        self.real.resize(n, 0.0);
        self.spectrum.resize(n / 2 + 1, Complex64::new(0.0, 0.0));
        self.scratch.resize(scratch_len, Complex64::new(0.0, 0.0));
        self.band_real.clear();
        self.band_spectrum.clear();
        self.plans = Some((Arc::clone(&forward), Arc::clone(&inverse)));
        self.len = n;
        (forward, inverse)
    }

    /// Analytic signal of `samples` as given; see [`analytic_signal`].
    pub fn analytic_signal(&mut self, samples: &[f64]) -> Result<Vec<Complex64>, DspError> {
        let scale = power_of_two_scale(check_finite(samples)?.max_abs);
        self.real_part_and_hilbert(samples, 1.0 / scale, 0.0, None)?;
        let to_output = scale / samples.len() as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| Complex64::new(x, h * to_output)).collect())
    }

    /// Envelope of `samples` as given; see [`envelope`].
    pub fn envelope(&mut self, samples: &[f64]) -> Result<Vec<f64>, DspError> {
        let scale = power_of_two_scale(check_finite(samples)?.max_abs);
        let inverse_scale = 1.0 / scale;
        self.real_part_and_hilbert(samples, inverse_scale, 0.0, None)?;
        let per_n = 1.0 / samples.len() as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| magnitude(x * inverse_scale, h * per_n) * scale).collect())
    }

    /// Envelope spectrum of `samples`; see [`envelope_spectrum`].
    pub fn envelope_spectrum(
        &mut self,
        samples: &[f64],
        sample_rate: SampleRate,
        shaft: ShaftSpeed,
        band: &BandSelection,
    ) -> Result<EnvelopeSpectrum, DspError> {
        let scan = check_record(samples)?;
        let scale = power_of_two_scale(scan.max_abs);
        let inverse_scale = 1.0 / scale;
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

        let scaled_mean = scan.scaled_sum(samples, inverse_scale) / n as f64;
        let real_part = self.real_part_and_hilbert(samples, inverse_scale, scaled_mean, bins)?;
        let (forward, _) = self.prepare(n);
        let per_n = 1.0 / n as f64;

        // Envelope into `real`, in place over the Hilbert transform it is made from.
        match real_part {
            RealPart::Input { offset } => {
                for (h, &x) in self.real.iter_mut().zip(samples) {
                    *h = magnitude(x * inverse_scale - offset, *h * per_n);
                }
            }
            RealPart::BandPassed => {
                for (h, &x) in self.real.iter_mut().zip(&self.band_real) {
                    *h = magnitude(x, *h) * per_n;
                }
            }
        }
        let envelope_mean = sum(&self.real) / n as f64;
        self.real.iter_mut().for_each(|e| *e -= envelope_mean);
        forward.process_with_scratch(&mut self.real, &mut self.spectrum, &mut self.scratch).map_err(fft_error)?;

        // `scale` is a power of two, so `scale / n` rounds exactly as `1 / n` does.
        let to_output = scale * per_n;
        let amplitude: Vec<f64> = self.spectrum.iter().map(|bin| magnitude(bin.re, bin.im) * to_output).collect();
        let (min, max) = min_max(&amplitude);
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

    /// Leaves `n` times the Hilbert transform of `samples * inverse_scale - offset` (band-passed to `bins` if
    /// given) in `self.real`, and, for a band-pass, `n` times the band-passed record in `self.band_real`. Says where
    /// the real part is.
    fn real_part_and_hilbert(
        &mut self,
        samples: &[f64],
        inverse_scale: f64,
        offset: f64,
        bins: Option<RangeInclusive<usize>>,
    ) -> Result<RealPart, DspError> {
        let n = samples.len();
        let (forward, inverse) = self.prepare(n);
        for (r, &x) in self.real.iter_mut().zip(samples) {
            *r = x * inverse_scale - offset;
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
        if n.is_multiple_of(2) {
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
    if n.is_multiple_of(2) {
        spectrum[n / 2].im = 0.0;
    }
}

fn fft_error(err: realfft::FftError) -> DspError {
    DspError::Fft { detail: err.to_string() }
}

/// `sqrt(re^2 + im^2)` without `hypot`'s overflow guards, which cost more than the FFTs here; safe because every
/// value it sees comes from a record divided by [`power_of_two_scale`] (magnitudes near 1, times at most `n`).
#[inline]
fn magnitude(re: f64, im: f64) -> f64 {
    (re * re + im * im).sqrt()
}

/// The power of two at or just below `max_abs` (1 for an all-zero record). Dividing a record by it changes only
/// exponents, so every result is the one an unscaled computation would give, times the scale, bit for bit; and it
/// keeps squares of samples far from overflow and underflow whatever the record's units.
pub(crate) fn power_of_two_scale(max_abs: f64) -> f64 {
    if max_abs == 0.0 {
        return 1.0;
    }
    let exponent = (max_abs.log2().floor() as i32).clamp(f64::MIN_EXP - 1, f64::MAX_EXP - 1);
    f64::from_bits(((exponent + 1023) as u64) << 52)
}

/// Accumulator lanes for reductions: independent partial results let the compiler vectorise a sum or a max that a
/// single running value would serialise on the adder's latency.
const LANES: usize = 8;

fn sum(values: &[f64]) -> f64 {
    let mut lanes = [0.0; LANES];
    let chunks = values.chunks_exact(LANES);
    let tail: f64 = chunks.remainder().iter().sum();
    for chunk in chunks {
        for (lane, &v) in lanes.iter_mut().zip(chunk) {
            *lane += v;
        }
    }
    lanes.iter().sum::<f64>() + tail
}

fn min_max(values: &[f64]) -> (f64, f64) {
    let mut min = [f64::INFINITY; LANES];
    let mut max = [f64::NEG_INFINITY; LANES];
    let chunks = values.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for ((lo, hi), &v) in min.iter_mut().zip(max.iter_mut()).zip(chunk) {
            // Comparisons rather than `f64::min`/`max` (no NaN reaches here), so this compiles to packed min/max.
            *lo = if v < *lo { v } else { *lo };
            *hi = if v > *hi { v } else { *hi };
        }
    }
    let fold = |init: f64, f: fn(f64, f64) -> f64, lanes: &[f64]| lanes.iter().chain(tail).fold(init, |a, &b| f(a, b));
    (fold(f64::INFINITY, f64::min, &min), fold(f64::NEG_INFINITY, f64::max, &max))
}

/// What one pass over a finite record learns: its largest magnitude and its sum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RecordScan {
    pub(crate) max_abs: f64,
    /// Sum of the samples; infinite only when the record is near the largest finite values.
    sum: f64,
}

impl RecordScan {
    /// Sum of `samples * inverse_scale`: the scan's sum scaled (exact for a power of two) unless that overflowed.
    fn scaled_sum(&self, samples: &[f64], inverse_scale: f64) -> f64 {
        if self.sum.is_finite() {
            self.sum * inverse_scale
        } else {
            samples.iter().map(|x| x * inverse_scale).sum()
        }
    }
}

/// Non-empty and finite, in one vectorisable pass: a NaN or an infinity anywhere makes the sum non-finite, so the
/// samples are searched for the bad one only then (a sum of finite samples near `f64::MAX` can overflow too; the
/// search then finds nothing and the record is accepted).
fn check_finite(samples: &[f64]) -> Result<RecordScan, DspError> {
    if samples.is_empty() {
        return Err(DspError::EmptyRecord);
    }
    let mut max_abs = [0.0_f64; LANES];
    let mut sums = [0.0_f64; LANES];
    let chunks = samples.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for ((m, s), &v) in max_abs.iter_mut().zip(sums.iter_mut()).zip(chunk) {
            let a = v.abs();
            // A plain comparison rather than `f64::max`, whose NaN rules cost extra instructions; NaN is caught
            // through the sum.
            *m = if a > *m { a } else { *m };
            *s += v;
        }
    }
    let sum = sums.iter().sum::<f64>() + tail.iter().sum::<f64>();
    if !sum.is_finite() {
        if let Some(index) = samples.iter().position(|v| !v.is_finite()) {
            return Err(DspError::NonFiniteSample { index, value: samples[index] });
        }
    }
    let max_abs = max_abs.iter().chain(tail).fold(0.0_f64, |a, &b| a.max(b.abs()));
    Ok(RecordScan { max_abs, sum })
}

/// A record an envelope spectrum can be made of: long enough, finite, not constant.
pub(crate) fn check_record(samples: &[f64]) -> Result<RecordScan, DspError> {
    let scan = check_finite(samples)?;
    if samples.len() < MIN_RECORD_SAMPLES {
        return Err(DspError::TooFewSamples { samples: samples.len(), min_samples: MIN_RECORD_SAMPLES });
    }
    let first = samples[0];
    if samples.iter().all(|&x| x == first) {
        return Err(DspError::ConstantRecord { value: first });
    }
    Ok(scan)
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
                let w = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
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
    fn one_pass_scan_finds_the_first_bad_sample_and_the_extremes() {
        for n in [1, 7, 8, 9, 35, 64] {
            let x = seeded_record(n, 3);
            let scan = check_finite(&x).unwrap();
            assert_eq!(scan.max_abs, x.iter().fold(0.0_f64, |m, v| m.max(v.abs())), "n = {n}");
            assert!((scan.sum - x.iter().sum::<f64>()).abs() < 1e-12, "n = {n}");
            assert!((sum(&x) - x.iter().sum::<f64>()).abs() < 1e-12, "n = {n}");
            let (lo, hi) = min_max(&x);
            assert_eq!(lo, x.iter().cloned().fold(f64::INFINITY, f64::min), "n = {n}");
            assert_eq!(hi, x.iter().cloned().fold(f64::NEG_INFINITY, f64::max), "n = {n}");
            for bad_index in [0, n / 2, n - 1] {
                let mut y = x.clone();
                y[bad_index] = f64::NAN;
                if bad_index + 1 < n {
                    y[n - 1] = f64::INFINITY;
                }
                let err = check_finite(&y).unwrap_err();
                assert!(matches!(err, DspError::NonFiniteSample { index, .. } if index == bad_index), "n = {n}: {err}");
            }
        }
    }

    #[test]
    fn power_of_two_scale_brackets_the_largest_magnitude() {
        for max_abs in [1e-310, 1e-300, 0.3, 1.0, 1.5, 2.0, 1e300, f64::MAX] {
            let scale = power_of_two_scale(max_abs);
            assert_eq!(scale.log2().fract(), 0.0, "{max_abs}: {scale} is not a power of two");
            let ratio = max_abs / scale;
            assert!(max_abs < f64::MIN_POSITIVE || (0.5..=2.0).contains(&ratio), "{max_abs} / {scale} = {ratio}");
        }
        assert_eq!(power_of_two_scale(0.0), 1.0);
    }

    #[test]
    fn nested_free_calls_do_not_share_the_thread_workspace() {
        let x = seeded_record(100, 5);
        let inner = with_thread_workspace(x.len(), |outer| {
            let nested = envelope(&x).unwrap();
            assert_eq!(outer.envelope(&x).unwrap(), nested);
            nested
        });
        assert_eq!(inner, envelope(&x).unwrap());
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
