//! Band-limited resampling of a whole record by its DFT: training and diagnosis bring faster records to a model's
//! rate with it, datasets bring real healthy records to a spec's rate. (`simulation::mix_with_healthy` still
//! resizes its own spectra when it mixes in the frequency domain.)
//!
//! Conventions:
//! - The record is one period of a periodic signal. Its spectrum (real FFT of length `n`, plans from
//!   [`FftPlanCache::global`], which keeps no plan of a length above [`FftPlanCache::MAX_CACHED_LEN`]) is truncated (down) or zero-padded (up) to the output length and inverse-transformed:
//!   the ideal sinc interpolator of a periodic band-limited signal, zero-phase, no ripple or transition band.
//! - Length rule: `n_out = round(n * to / from)`, rounding half away from zero. The output spans the same period as
//!   the input, so its rate is `n_out * from / n`: exactly `to` when `n * to / from` is a whole number, otherwise off
//!   by less than `0.5 / n_out` relative (the 48 kHz CWRU healthy record's first half, 121 969 samples, goes to
//!   30 492 samples at an effective 11 999.90 Hz instead of 12 000 Hz).
//! - Anti-alias cut at the lower Nyquist: bins `k = 0..=min(n, n_out) / 2` are kept, scaled by `n_out / n` (so
//!   amplitudes are preserved), every other bin is zero. Nothing above the lower of the two Nyquist frequencies
//!   survives, so nothing aliases.
//! - The Nyquist bin: going down to an even `n_out`, the output's Nyquist bin is left empty (a real sequence cannot
//!   carry a phase there, and keeping it would fold content at `+f` and `-f` onto one bin); going up from an even
//!   `n`, the input's Nyquist bin (which stood for `+f` and `-f` at once) is split evenly between the two bins it
//!   becomes, so a cosine at the old Nyquist keeps its amplitude. `n_out == n` is a copy.
//! - DC and (even lengths) Nyquist bins are made exactly real before the inverse transform, dropping rounding
//!   residue; the output includes the `1 / n_out` of the inverse DFT.

use num_complex::Complex64;

use super::plan::FftPlanCache;
use crate::domain::SampleRate;

/// Most samples a resampled record may have: 2^26 (512 MiB of `f64`), the simulation's own bound.
pub const MAX_RESAMPLED_SAMPLES: usize = 1 << 26;

/// What is wrong with a record or a rate pair given to [`resample`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResampleError {
    #[error("the record to resample is empty")]
    EmptyRecord,
    #[error("sample {index} of the record to resample is {value}; every sample must be a finite number")]
    NonFiniteSample { index: usize, value: f64 },
    #[error(
        "resampling {samples} samples from {from_hz} Hz to {to_hz} Hz leaves no sample (round(n x to / from) = 0); \
         the record needs at least {min_samples} samples"
    )]
    NoOutputSamples { samples: usize, from_hz: f64, to_hz: f64, min_samples: usize },
    #[error(
        "resampling {samples} samples from {from_hz} Hz to {to_hz} Hz gives {output_samples} samples, more than the \
         {max_samples} allowed"
    )]
    TooManySamples { samples: usize, from_hz: f64, to_hz: f64, output_samples: f64, max_samples: usize },
    /// The FFT library rejected a call; buffers are sized from the plans, so this means a bug here, not bad input.
    #[error("FFT failed while resampling: {detail}")]
    Fft { detail: String },
}

/// Relative difference within which two rates are one rate (left as it is, not resampled).
const SAME_RATE_TOLERANCE: f64 = 1e-9;

/// Whether a record at `rate` is faster than `than` by more than rounding, so that it is resampled down to it.
pub fn is_faster(rate: SampleRate, than: SampleRate) -> bool {
    rate.hz() > than.hz() * (1.0 + SAME_RATE_TOLERANCE)
}

/// Number of samples [`resample`] gives for `samples` samples: `round(samples * to / from)` (module docs).
#[allow(
    clippy::cast_possible_truncation,
    reason = "both casts are of whole numbers: `n_out` is checked to lie in 1..=MAX_RESAMPLED_SAMPLES, and \
              `min_samples` saturates at usize::MAX for absurd ratios, as its error wants"
)]
pub fn resampled_len(samples: usize, from: SampleRate, to: SampleRate) -> Result<usize, ResampleError> {
    if samples == 0 {
        return Err(ResampleError::EmptyRecord);
    }
    let exact = samples as f64 * to.hz() / from.hz();
    let n_out = exact.round();
    if n_out < 1.0 {
        // round(m * to / from) >= 1 needs m * to / from >= 0.5.
        let min_samples = (0.5 * from.hz() / to.hz()).ceil();
        return Err(ResampleError::NoOutputSamples {
            samples,
            from_hz: from.hz(),
            to_hz: to.hz(),
            min_samples: min_samples as usize,
        });
    }
    // `n_out` is finite or +inf here (both rates are finite and positive), so a plain comparison suffices.
    if n_out > MAX_RESAMPLED_SAMPLES as f64 {
        return Err(ResampleError::TooManySamples {
            samples,
            from_hz: from.hz(),
            to_hz: to.hz(),
            output_samples: n_out,
            max_samples: MAX_RESAMPLED_SAMPLES,
        });
    }
    Ok(n_out as usize)
}

/// The record band-limited and resampled from rate `from` to rate `to` (module docs for the conventions).
///
/// Rates are [`SampleRate`]s, so a zero, negative or non-finite rate is refused where it is parsed
/// ([`SampleRate::new`]); the record must be non-empty and finite, and give between 1 and
/// [`MAX_RESAMPLED_SAMPLES`] samples.
pub fn resample(samples: &[f64], from: SampleRate, to: SampleRate) -> Result<Vec<f64>, ResampleError> {
    let n_out = resampled_len(samples.len(), from, to)?;
    if let Some((index, &value)) = samples.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ResampleError::NonFiniteSample { index, value });
    }
    resample_to_len(samples, n_out)
}

/// `samples` (non-empty) resampled to `n_out >= 1` samples over the same period.
fn resample_to_len(samples: &[f64], n_out: usize) -> Result<Vec<f64>, ResampleError> {
    let n = samples.len();
    if n_out == n {
        return Ok(samples.to_vec());
    }
    let cache = FftPlanCache::global();
    let fft_error = |e: realfft::FftError| ResampleError::Fft { detail: e.to_string() };
    let forward = cache.real_forward(n);
    let mut input = samples.to_vec();
    let mut spectrum = forward.make_output_vec();
    forward.process(&mut input, &mut spectrum).map_err(fft_error)?;

    let mut resized = vec![Complex64::new(0.0, 0.0); n_out / 2 + 1];
    let scale = n_out as f64 / n as f64;
    let last = (n / 2).min(n_out / 2);
    for (out, bin) in resized.iter_mut().zip(&spectrum).take(last + 1) {
        *out = bin * scale;
    }
    if n_out > n && n.is_multiple_of(2) {
        resized[n / 2] *= 0.5;
    }
    if n_out < n && n_out.is_multiple_of(2) {
        resized[n_out / 2] = Complex64::new(0.0, 0.0);
    }
    resized[0].im = 0.0;
    if n_out.is_multiple_of(2) {
        resized[n_out / 2].im = 0.0;
    }
    let inverse = cache.real_inverse(n_out);
    let mut out = inverse.make_output_vec();
    inverse.process(&mut resized, &mut out).map_err(fft_error)?;
    let per_n = 1.0 / n_out as f64;
    out.iter_mut().for_each(|v| *v *= per_n);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;

    fn rate(hz: f64) -> SampleRate {
        SampleRate::new(hz).unwrap()
    }

    /// Slow reference written from the definition: naive DFT coefficients of the input, then the trigonometric sum of
    /// the bins below the lower Nyquist at the output's instants `j / n_out` of the period (the Nyquist bins as the
    /// module docs state).
    fn naive_resample(x: &[f64], n_out: usize) -> Vec<f64> {
        let n = x.len();
        if n_out == n {
            return x.to_vec();
        }
        let coef: Vec<Complex64> = (0..=n / 2)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(i, &v)| Complex64::from_polar(v, -TAU * ((k * i) % n) as f64 / n as f64))
                    .sum::<Complex64>()
                    / n as f64
            })
            .collect();
        let last = (n / 2).min(n_out / 2);
        (0..n_out)
            .map(|j| {
                let mut acc = coef[0].re;
                for (k, c) in coef.iter().enumerate().take(last + 1).skip(1) {
                    let weight = if n_out < n && n_out.is_multiple_of(2) && k == n_out / 2 {
                        0.0
                    } else if n_out > n && n.is_multiple_of(2) && k == n / 2 {
                        1.0
                    } else {
                        2.0
                    };
                    acc += weight * (c * Complex64::from_polar(1.0, TAU * ((k * j) % n_out) as f64 / n_out as f64)).re;
                }
                acc
            })
            .collect()
    }

    fn assert_close(fast: &[f64], slow: &[f64], tolerance: f64, what: &str) {
        assert_eq!(fast.len(), slow.len(), "{what}: lengths");
        if let Some(i) = (0..fast.len()).find(|&i| (fast[i] - slow[i]).abs() > tolerance) {
            panic!("{what}: first difference at index {i}: {} vs {}", fast[i], slow[i]);
        }
    }

    /// Rate pairs covering whole and fractional ratios both ways, and equal rates.
    const RATES: [(f64, f64); 10] = [
        (48_000.0, 12_000.0),
        (12_000.0, 48_000.0),
        (48_000.0, 64_000.0),
        (64_000.0, 48_000.0),
        (44_100.0, 48_000.0),
        (48_000.0, 44_100.0),
        (25_600.0, 12_000.0),
        (3.0, 7.0),
        (7.0, 2.0),
        (12_000.0, 12_000.0),
    ];

    #[test]
    fn faster_means_beyond_rounding() {
        let rate = |hz: f64| SampleRate::new(hz).unwrap();
        assert!(is_faster(rate(48_000.0), rate(12_000.0)) && is_faster(rate(40_000.0), rate(12_000.0)));
        assert!(!is_faster(rate(12_000.0), rate(48_000.0)));
        assert!(
            !is_faster(rate(12_000.0), rate(12_000.0)) && !is_faster(rate(12_000.0 * (1.0 + 1e-12)), rate(12_000.0))
        );
        assert!(is_faster(rate(12_000.0 * (1.0 + 1e-6)), rate(12_000.0)));
    }

    #[test]
    fn fft_resampling_matches_the_naive_dft_reference_over_many_sizes_and_ratios() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let sizes: Vec<usize> = (1..=40).chain([63, 64, 97, 128, 250, 331, 1000]).collect();
        for &(from_hz, to_hz) in &RATES {
            for &n in &sizes {
                let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let what = format!("n {n}, {from_hz} Hz -> {to_hz} Hz");
                let fast = match resample(&x, rate(from_hz), rate(to_hz)) {
                    Ok(y) => y,
                    Err(ResampleError::NoOutputSamples { .. }) => {
                        assert!((n as f64 * to_hz / from_hz).round() < 1.0, "{what}");
                        continue;
                    }
                    Err(e) => panic!("{what}: {e}"),
                };
                let n_out = (n as f64 * to_hz / from_hz).round() as usize;
                assert_eq!(fast.len(), n_out, "{what}: length rule");
                assert_close(&fast, &naive_resample(&x, n_out), 1e-9, &what);
            }
        }
    }

    #[test]
    fn whole_ratio_downsampling_is_a_low_pass_then_every_kth_sample() {
        // Independent of the spectrum surgery: low-pass at the new Nyquist by a naive DFT at the input's length, keep
        // every `factor`-th sample.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for factor in [2usize, 3, 4, 5] {
            for n_out in [1usize, 2, 3, 7, 8, 25, 64] {
                let n = n_out * factor;
                let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let keep_below = n.div_ceil(2 * factor);
                let coef: Vec<Complex64> = (0..keep_below)
                    .map(|k| {
                        x.iter()
                            .enumerate()
                            .map(|(i, &v)| Complex64::from_polar(v, -TAU * ((k * i) % n) as f64 / n as f64))
                            .sum()
                    })
                    .collect();
                let slow: Vec<f64> = (0..n)
                    .step_by(factor)
                    .map(|i| {
                        let mut acc = coef[0].re;
                        for (k, c) in coef.iter().enumerate().skip(1) {
                            acc += 2.0 * (c * Complex64::from_polar(1.0, TAU * ((k * i) % n) as f64 / n as f64)).re;
                        }
                        acc / n as f64
                    })
                    .collect();
                let fast = resample(&x, rate(1000.0 * factor as f64), rate(1000.0)).unwrap();
                assert_close(&fast, &slow, 1e-9, &format!("n {n}, factor {factor}"));
            }
        }
    }

    #[test]
    fn tones_below_the_new_nyquist_keep_amplitude_and_phase_and_tones_above_vanish() {
        // Whole numbers of cycles over the record, so the periodic model is exact: the output is the tones at the
        // output's own instants (closed form), seeded amplitudes and phases.
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for &(from_hz, to_hz) in &RATES {
            for seconds in [0.25, 1.0] {
                let n = (from_hz * seconds).round() as usize;
                if n < 4 || (n as f64 * to_hz / from_hz).fract() != 0.0 {
                    continue;
                }
                let lower_nyquist = from_hz.min(to_hz) / 2.0;
                let cycles_max = (lower_nyquist * seconds).ceil() as usize;
                let mut below = Vec::new();
                let mut above = Vec::new();
                for _ in 0..4 {
                    let cycles = rng.random_range(1..cycles_max.max(2)) as f64;
                    let tone = (cycles / seconds, rng.random_range(0.1..2.0), rng.random_range(0.0..TAU));
                    if tone.0 < lower_nyquist {
                        below.push(tone);
                    }
                    // Above the lower Nyquist and strictly below the input's (only when going down).
                    let first_above = (lower_nyquist * seconds).floor() as usize + 1;
                    if first_above <= n / 2 {
                        let cycles = rng.random_range(first_above..=n / 2) as f64;
                        let tone = (cycles / seconds, rng.random_range(0.1..2.0), rng.random_range(0.0..TAU));
                        if tone.0 > lower_nyquist && tone.0 < from_hz / 2.0 {
                            above.push(tone);
                        }
                    }
                }
                let at = |tones: &[(f64, f64, f64)], t: f64| -> f64 {
                    tones.iter().map(|&(f, a, p)| a * (TAU * f * t + p).cos()).sum()
                };
                let x: Vec<f64> = (0..n)
                    .map(|i| {
                        let t = i as f64 / from_hz;
                        at(&below, t) + at(&above, t)
                    })
                    .collect();
                let y = resample(&x, rate(from_hz), rate(to_hz)).unwrap();
                let expected: Vec<f64> = (0..y.len()).map(|j| at(&below, j as f64 / to_hz)).collect();
                let what = format!("n {n}, {from_hz} Hz -> {to_hz} Hz, kept {below:?}, removed {above:?}");
                assert_close(&y, &expected, 1e-8, &what);
            }
        }
    }

    #[test]
    fn a_cosine_at_the_old_nyquist_keeps_its_amplitude_going_up_and_vanishes_at_the_new_one_going_down() {
        let n = 16;
        let alternating: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.5 } else { -1.5 }).collect();
        let up = resample(&alternating, rate(2.0), rate(6.0)).unwrap();
        let expected: Vec<f64> = (0..3 * n).map(|j| 1.5 * (TAU * 0.5 * j as f64 / 3.0).cos()).collect();
        assert_close(&up, &expected, 1e-12, "old Nyquist going up");
        // 4 Hz at 16 Hz sampled down to 8 Hz sits on the new Nyquist: removed, not folded.
        let tone: Vec<f64> = (0..n).map(|i| (TAU * 4.0 * i as f64 / 16.0 + 0.4).cos() + 0.25).collect();
        let down = resample(&tone, rate(16.0), rate(8.0)).unwrap();
        assert_close(&down, &[0.25; 8], 1e-12, "new Nyquist going down");
    }

    #[test]
    fn the_length_rule_rounds_half_away_from_zero() {
        for (n, from_hz, to_hz, expected) in
            [(10usize, 4.0, 1.0, 3usize), (9, 4.0, 1.0, 2), (6, 4.0, 1.0, 2), (2, 4.0, 1.0, 1), (3, 3.0, 7.0, 7)]
        {
            assert_eq!(resampled_len(n, rate(from_hz), rate(to_hz)).unwrap(), expected, "n {n}");
            let x = vec![1.0; n];
            assert_eq!(resample(&x, rate(from_hz), rate(to_hz)).unwrap().len(), expected, "n {n}");
        }
        // The CWRU healthy record's first half at 48 kHz, brought to 12 kHz.
        assert_eq!(resampled_len(121_969, rate(48_000.0), rate(12_000.0)).unwrap(), 30_492);
    }

    #[test]
    fn bad_input_is_a_typed_error_naming_what_is_wrong() {
        let r = rate(1000.0);
        assert_eq!(resample(&[], r, r), Err(ResampleError::EmptyRecord));
        let err = resample(&[0.0, 1.0, 2.0, f64::NAN, 4.0], r, rate(500.0)).unwrap_err();
        assert!(matches!(err, ResampleError::NonFiniteSample { index: 3, .. }), "{err}");
        assert!(err.to_string().contains("sample 3"), "{err}");
        let err = resample(&[0.0, f64::NEG_INFINITY], r, r).unwrap_err();
        assert!(matches!(err, ResampleError::NonFiniteSample { index: 1, value } if value == f64::NEG_INFINITY));
        let err = resample(&[1.0], rate(48_000.0), rate(12_000.0)).unwrap_err();
        assert_eq!(
            err,
            ResampleError::NoOutputSamples { samples: 1, from_hz: 48_000.0, to_hz: 12_000.0, min_samples: 2 }
        );
        assert!(err.to_string().contains("at least 2 samples"), "{err}");
        let err = resample(&[1.0; 100], rate(1.0), rate(1.0e6)).unwrap_err();
        assert!(
            matches!(err, ResampleError::TooManySamples { output_samples, .. } if output_samples == 1.0e8),
            "{err}"
        );
        // Rates are parsed before they get here: zero, negative and non-finite rates never become a SampleRate.
        for hz in [0.0, -12_000.0, f64::NAN, f64::INFINITY] {
            let err = SampleRate::new(hz).unwrap_err();
            assert!(matches!(err, crate::domain::DomainError::SampleRate { .. }), "{hz}: {err}");
        }
    }
}
