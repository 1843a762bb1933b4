//! `K d^e` for the contact law's fixed exponent, without `exp`/`ln`: they were 40 % of a run's profile.
//!
//! With `d = 2^k m`, `m` in `[1, 2)`: `K d^e = K (2^k)^e m^e`. The first factor comes from a table over the binary
//! exponent (each entry a correctly rounded `powf`); `m^e` from a degree-6 Taylor polynomial about the centre `c`
//! of one of 64 segments of `[1, 2)`: `m^e = c^e sum_n binom(e, n) ((m - c)/c)^n`, whose remainder is below
//! `|binom(e, 7)| (1/128)^7 < 1e-17` for `e` in `[1, 2]`. Accuracy is a few ulp (tested against `powf`).

const SEGMENT_BITS: u32 = 6;
const SEGMENTS: usize = 1 << SEGMENT_BITS;
const DEGREE: usize = 6;
const MANTISSA_MASK: u64 = (1 << 52) - 1;

#[derive(Debug, Clone)]
pub(crate) struct ScaledPower {
    exponent: f64,
    stiffness: f64,
    /// `K (2^(b - 1023))^e` for biased binary exponents `b` in 0..2048 (entry 0, subnormals, is unused).
    scale: Vec<f64>,
    /// Per segment: its centre, then the Taylor coefficients in `(m - centre)`, lowest order first.
    segments: Vec<[f64; DEGREE + 2]>,
}

impl ScaledPower {
    /// `stiffness` finite and positive, `exponent` in [1, 2] (the contact law's checked ranges).
    pub(crate) fn new(stiffness: f64, exponent: f64) -> Self {
        let scale =
            (0..2048).map(|b: i32| if b == 0 { 0.0 } else { stiffness * 2f64.powi(b - 1023).powf(exponent) }).collect();
        let segments = (0..SEGMENTS)
            .map(|s| {
                let centre = 1.0 + (s as f64 + 0.5) / SEGMENTS as f64;
                let mut row = [0.0; DEGREE + 2];
                row[0] = centre;
                let mut binom = 1.0;
                let mut coef = centre.powf(exponent);
                for n in 0..=DEGREE {
                    row[n + 1] = binom * coef;
                    binom *= (exponent - n as f64) / (n as f64 + 1.0);
                    coef /= centre;
                }
                row
            })
            .collect();
        Self { exponent, stiffness, scale, segments }
    }

    /// `K d^e` for a compressed ball (`d > 0`).
    #[inline]
    pub(crate) fn eval(&self, d: f64) -> f64 {
        let bits = d.to_bits();
        let biased = (bits >> 52) as usize;
        if biased == 0 || biased >= 2047 {
            // Subnormal, infinite or NaN compressions never occur in a sane run; keep them exact anyway.
            return self.stiffness * d.powf(self.exponent);
        }
        let mantissa = bits & MANTISSA_MASK;
        let row = &self.segments[(mantissa >> (52 - SEGMENT_BITS)) as usize];
        let t = f64::from_bits(mantissa | (1023 << 52)) - row[0];
        let mut p = row[DEGREE + 1];
        for n in (1..=DEGREE).rev() {
            p = p * t + row[n];
        }
        p * self.scale[biased]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matches_powf_to_a_few_ulp() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for exponent in [1.0, 1.42, 1.46, 1.48, 1.5, 1.77, 2.0] {
            let k = 5.46e9;
            let power = ScaledPower::new(k, exponent);
            // Log-uniform over compressions from 1e-15 m to 1 mm, plus segment and binade edges.
            let mut samples: Vec<f64> = (0..20_000).map(|_| 10f64.powf(rng.random_range(-15.0..-3.0))).collect();
            samples.extend([1.0, 2.0, 0.5, 1.0 - 1e-16, 1.5, 1.0 + 1.0 / 64.0, 3.814697265625e-6]);
            samples.push(f64::MIN_POSITIVE / 4.0);
            for (i, &d) in samples.iter().enumerate() {
                let exact = k * d.powf(exponent);
                let fast = power.eval(d);
                let rel = if exact == 0.0 { fast.abs() } else { ((fast - exact) / exact).abs() };
                assert!(rel < 1e-14, "exponent {exponent}: sample {i}, d = {d:e}: {fast:e} vs {exact:e} ({rel:e})");
            }
        }
    }
}
