//! What every transform of a record checks and shares: the record is non-empty, finite and (for an envelope
//! spectrum) long enough and not constant, found in one vectorisable pass; and a power-of-two scale that keeps any
//! finite record's squares and fourth powers far from overflow and underflow without changing a bit of the result.

use super::error::DspError;

/// Fewest samples an envelope spectrum is computed from: below that the spectrum has at most 8 bins, which resolves
/// no bearing frequency and means the record was cut wrongly.
pub const MIN_RECORD_SAMPLES: usize = 16;

/// The power of two at or just below `max_abs` (1 for an all-zero record). Dividing a record by it changes only
/// exponents, so every result is the one an unscaled computation would give, times the scale, bit for bit; and it
/// keeps squares of samples far from overflow and underflow whatever the record's units.
pub(super) fn power_of_two_scale(max_abs: f64) -> f64 {
    if max_abs == 0.0 {
        return 1.0;
    }
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the floor of log2 of a finite positive f64 lies in [-1075, 1024], clamped to the normal exponents"
    )]
    let exponent = (max_abs.log2().floor() as i32).clamp(f64::MIN_EXP - 1, f64::MAX_EXP - 1);
    f64::from_bits(((exponent + 1023) as u64) << 52)
}

/// Accumulator lanes for reductions: independent partial results let the compiler vectorise a sum or a max that a
/// single running value would serialise on the adder's latency.
const LANES: usize = 8;

pub(super) fn sum(values: &[f64]) -> f64 {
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

pub(super) fn min_max(values: &[f64]) -> (f64, f64) {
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
pub(super) struct RecordScan {
    pub(super) max_abs: f64,
    /// Sum of the samples; infinite only when the record is near the largest finite values.
    sum: f64,
}

impl RecordScan {
    /// Sum of `samples * inverse_scale`: the scan's sum scaled (exact for a power of two) unless that overflowed.
    pub(super) fn scaled_sum(&self, samples: &[f64], inverse_scale: f64) -> f64 {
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
pub(super) fn check_finite(samples: &[f64]) -> Result<RecordScan, DspError> {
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
pub(super) fn check_record(samples: &[f64]) -> Result<RecordScan, DspError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn seeded_record(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.random_range(-1.0..1.0) + 0.3).collect()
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
}
