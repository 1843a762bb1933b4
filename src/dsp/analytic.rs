//! Analytic signal and envelope (thesis eq. 53) on a reusable workspace of plans and buffers.
//!
//! The analytic signal is the one `scipy.signal.hilbert` returns: the DFT of the record at its own length `n` (no
//! padding), weighted by eq. 53 (bin 0 and, for even `n`, bin `n/2` by 1; bins `1..(n+1)/2` by 2; the rest by 0),
//! inverse transformed. Its real part is the record itself, so only its imaginary part, the Hilbert transform, is
//! computed: the spectrum `-i sgn(k) X[k]` (zero at bin 0 and at the even-length Nyquist bin) goes through one inverse
//! *real* FFT. That is the same eq. 53 result at half the cost of the complex inverse transform of length `n`.
//!
//! A band-pass is applied in the frequency domain while building the analytic signal: the bins outside a given range
//! are set to zero, then both the band-passed record and its Hilbert transform come out of inverse real FFTs. That is
//! an exact (brick-wall, zero-phase, circular) filter of the record as the DFT sees it, at no cost beyond the
//! transforms the envelope needs anyway. Which bins a band keeps is `super::band`'s business.
//!
//! Every record is first divided by a power of two near its largest magnitude and the results multiplied back: that
//! is exact (only exponents change), and it lets magnitudes be plain `sqrt(re^2 + im^2)` (much faster than `hypot`)
//! for any finite record, whatever its units.
//!
//! An [`EnvelopeWorkspace`] keeps the plans and buffers of the last length it saw; reuse one per thread to make
//! repeated envelope spectra of equal-length records allocation-free apart from the returned vectors.

use std::cell::RefCell;
use std::fmt;
use std::ops::RangeInclusive;
use std::sync::Arc;

use num_complex::Complex64;

use super::error::DspError;
use super::plan::{FftPlanCache, RealForward, RealInverse};
use super::record::{check_finite, power_of_two_scale, sum, RecordScan};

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
        self.real_part_and_hilbert(samples, 1.0 / scale, 0.0, None, &mut |_| {})?;
        let to_output = scale / samples.len() as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| Complex64::new(x, h * to_output)).collect())
    }

    /// Envelope of `samples` as given; see [`envelope`].
    pub fn envelope(&mut self, samples: &[f64]) -> Result<Vec<f64>, DspError> {
        let scale = power_of_two_scale(check_finite(samples)?.max_abs);
        let inverse_scale = 1.0 / scale;
        self.real_part_and_hilbert(samples, inverse_scale, 0.0, None, &mut |_| {})?;
        let per_n = 1.0 / samples.len() as f64;
        Ok(samples.iter().zip(&self.real).map(|(&x, &h)| magnitude(x * inverse_scale, h * per_n) * scale).collect())
    }

    /// `|rfft(env - mean(env))| / n` for bins `0..=n/2`, with `env` the envelope of the mean-removed record
    /// band-passed to `bins` (all bins for `None`): the envelope spectrum's amplitude. `scan` is the record's, from
    /// [`super::record::check_record`].
    ///
    /// `on_transform` sees the one-sided DFT of the mean-removed record divided by a power of two (see the module
    /// docs), before the band-pass and the Hilbert step change it.
    pub(super) fn envelope_amplitude(
        &mut self,
        samples: &[f64],
        scan: &RecordScan,
        bins: Option<RangeInclusive<usize>>,
        on_transform: &mut dyn FnMut(&[Complex64]),
    ) -> Result<Vec<f64>, DspError> {
        let scale = power_of_two_scale(scan.max_abs);
        let inverse_scale = 1.0 / scale;
        let n = samples.len();
        let scaled_mean = scan.scaled_sum(samples, inverse_scale) / n as f64;
        let real_part = self.real_part_and_hilbert(samples, inverse_scale, scaled_mean, bins, on_transform)?;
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
        Ok(self.spectrum.iter().map(|bin| magnitude(bin.re, bin.im) * to_output).collect())
    }

    /// Leaves `n` times the Hilbert transform of `samples * inverse_scale - offset` (band-passed to `bins` if
    /// given) in `self.real`, and, for a band-pass, `n` times the band-passed record in `self.band_real`. Says where
    /// the real part is. `on_transform` sees the forward transform of `samples * inverse_scale - offset`.
    fn real_part_and_hilbert(
        &mut self,
        samples: &[f64],
        inverse_scale: f64,
        offset: f64,
        bins: Option<RangeInclusive<usize>>,
        on_transform: &mut dyn FnMut(&[Complex64]),
    ) -> Result<RealPart, DspError> {
        let n = samples.len();
        let (forward, inverse) = self.prepare(n);
        for (r, &x) in self.real.iter_mut().zip(samples) {
            *r = x * inverse_scale - offset;
        }
        forward.process_with_scratch(&mut self.real, &mut self.spectrum, &mut self.scratch).map_err(fft_error)?;
        on_transform(&self.spectrum);

        let real_part = match bins {
            None => RealPart::Input { offset },
            Some(bins) => {
                self.band_pass(&inverse, &bins)?;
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

    /// Zeroes the bins of `self.spectrum` outside `bins` and leaves `n` times the band-passed record in
    /// `self.band_real`.
    fn band_pass(&mut self, inverse: &RealInverse, bins: &RangeInclusive<usize>) -> Result<(), DspError> {
        let n = self.len;
        for (k, bin) in self.spectrum.iter_mut().enumerate() {
            if !bins.contains(&k) {
                *bin = Complex64::new(0.0, 0.0);
            }
        }
        self.band_spectrum.clear();
        self.band_spectrum.extend_from_slice(&self.spectrum);
        self.band_real.resize(n, 0.0);
        clear_edge_imaginary(&mut self.band_spectrum, n);
        inverse.process_with_scratch(&mut self.band_spectrum, &mut self.band_real, &mut self.scratch).map_err(fft_error)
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
