//! The fast kurtogram (Antoni 2007, "Fast computation of the kurtogram for the detection of transient faults"):
//! spectral kurtosis of the record over a 1/3-binary tree of frequency bands, to find the band where the record is
//! most impulsive, i.e. where a bearing fault's repeated impacts ring a resonance.
//!
//! Band layout, with `fs` the sample rate and the band `i` of a row covering `[i bw, (i + 1) bw]` Hz:
//! - level 0: the whole band, `bw = fs / 2`;
//! - binary level `k` (`1..=max_level`): `2^k` bands, `bw = fs / 2^(k+1)`;
//! - ternary level `k + log2(3) - 1` (about `k + 0.585`, for `k` in `1..max_level`): each band of level `k` split
//!   in three, `3 2^k` bands, `bw = fs / (3 2^(k+1))`.
//!
//! Filter bank: every band signal is complex, its nominal band on `[0, rate / 2]` of its own sample rate. A node is
//! split in two by complex band-pass FIR filters (a Hamming-windowed sinc low-pass, [`BINARY_TAPS`] taps, modulated
//! to `rate / 8` and `3 rate / 8`) and decimated by 2; the upper child is multiplied by `(-1)^j` so its band lies on
//! `[0, rate / 2]` again. Ternary splits use a [`TERNARY_TAPS`]-tap low-pass modulated to `rate / 12`, `3 rate / 12`
//! and `5 rate / 12`, decimated by 3. The pass bands are wider than the nominal bands (see [`PASS_BAND_SPAN`]), so
//! neighbouring bands overlap: the kurtogram ranks bands, it is not a perfect-reconstruction bank.
//! Filtering is in "valid" mode (no output that reaches before the start of the input), so no start-up transient
//! enters a kurtosis.
//!
//! Kurtosis of a band signal `y` is the excess kurtosis `E|y - ȳ|^4 / (E|y - ȳ|^2)^2 - 2` of a complex signal (0
//! for circular Gaussian noise); level 0 is the analytic signal of the whole band, so all rows use that one estimator.
//! A band with no energy has kurtosis 0. The record's mean is removed first.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::envelope::analytic_signal;
use super::DspError;
use crate::domain::SampleRate;

/// Taps of the binary split filters.
pub const BINARY_TAPS: usize = 33;
/// Taps of the ternary split filters: the pass band is 2/3 as wide, so the filter is 3/2 as long.
pub const TERNARY_TAPS: usize = 49;
/// Width of each split filter's pass band (-6 dB to -6 dB) as a fraction of the decimated rate. Above the nominal
/// 1/2, so a component at a band edge (3 kHz at 12 kHz is an edge at every level) passes both neighbours at nearly
/// full gain instead of being halved between them; below 1, so no part of a band aliases onto itself when decimated.
/// Antoni's 2007 filters use the same proportion.
pub const PASS_BAND_SPAN: f64 = 0.8;
/// Fewest samples a band signal of the deepest level may have: fewer make the kurtosis estimate too noisy to rank
/// bands by (its spread on Gaussian noise is roughly `sqrt(8 / m)` for `m` samples).
pub const MIN_BAND_SAMPLES: usize = 64;

/// Unchecked kurtogram settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KurtogramParams {
    /// Deepest binary level: the finest bands are `fs / 2^(max_level + 1)` wide.
    pub max_level: usize,
}

impl Default for KurtogramParams {
    /// Level 6: bands down to fs / 128 (94 Hz at 12 kHz), and a 1 s record at 12 kHz still leaves about 150 samples
    /// per band at the deepest level.
    fn default() -> Self {
        Self { max_level: 6 }
    }
}

impl KurtogramParams {
    /// Deepest level accepted: 2^21 bands is beyond any use and a typo guard.
    pub const MAX_LEVEL: usize = 20;

    pub fn new(max_level: usize) -> Self {
        Self { max_level }
    }

    pub fn max_level(mut self, max_level: usize) -> Self {
        self.max_level = max_level;
        self
    }

    pub fn check(self) -> Result<CheckedKurtogram, DspError> {
        if !(1..=Self::MAX_LEVEL).contains(&self.max_level) {
            return Err(DspError::InvalidKurtogramParam {
                field: "max_level",
                expected: "between 1 and 20",
                value: self.max_level,
            });
        }
        let binary = low_pass(BINARY_TAPS, PASS_BAND_SPAN / 4.0);
        let ternary = low_pass(TERNARY_TAPS, PASS_BAND_SPAN / 6.0);
        Ok(CheckedKurtogram {
            max_level: self.max_level,
            binary: [modulate(&binary, 1.0 / 8.0), modulate(&binary, 3.0 / 8.0)],
            ternary: [modulate(&ternary, 1.0 / 12.0), modulate(&ternary, 3.0 / 12.0), modulate(&ternary, 5.0 / 12.0)],
        })
    }
}

/// Checked settings with the filter bank built; run it on records with [`CheckedKurtogram::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedKurtogram {
    max_level: usize,
    /// Lower and upper binary split filters, stored time-reversed so filtering is a dot product.
    binary: [Vec<Complex64>; 2],
    /// The three ternary split filters, time-reversed.
    ternary: [Vec<Complex64>; 3],
}

/// Level and kurtosis of the band a kurtogram chose, carried with the demodulation band it gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KurtogramPeak {
    /// Level in the 1/3-binary tree (0, 1, 1.585, 2, 2.585, ...).
    pub level: f64,
    /// Excess kurtosis of the band signal.
    pub kurtosis: f64,
}

/// One band of the kurtogram.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KurtogramBand {
    pub level: f64,
    pub centre_hz: f64,
    pub bandwidth_hz: f64,
    pub kurtosis: f64,
}

impl KurtogramBand {
    pub fn low_hz(&self) -> f64 {
        self.centre_hz - self.bandwidth_hz / 2.0
    }

    pub fn high_hz(&self) -> f64 {
        self.centre_hz + self.bandwidth_hz / 2.0
    }
}

/// One row of the kurtogram: the bands of one level, lowest frequency first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KurtogramLevel {
    /// Level in the 1/3-binary tree.
    pub level: f64,
    /// Width of every band of the row; band `i` covers `[i bandwidth_hz, (i + 1) bandwidth_hz]`.
    pub bandwidth_hz: f64,
    /// Excess kurtosis of each band.
    pub kurtosis: Vec<f64>,
}

/// All rows of a fast kurtogram and its most impulsive band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kurtogram {
    /// Rows in order of increasing level: 0, 1, 1.585, 2, ..., max_level.
    pub levels: Vec<KurtogramLevel>,
    /// The band of highest kurtosis (the coarsest, then lowest, one on ties).
    pub best: KurtogramBand,
}

/// Fast kurtogram of `samples`; see the module docs.
pub fn fast_kurtogram(
    samples: &[f64],
    sample_rate: SampleRate,
    params: &KurtogramParams,
) -> Result<Kurtogram, DspError> {
    params.check()?.run(samples, sample_rate)
}

impl CheckedKurtogram {
    pub fn max_level(&self) -> usize {
        self.max_level
    }

    /// Shortest record this kurtogram accepts: every band of the deepest binary and ternary levels must keep at
    /// least [`MIN_BAND_SAMPLES`] samples after valid-mode filtering and decimation.
    pub fn min_samples(&self) -> usize {
        // Walk the tree upwards: a node of length `m` gives children of length `(m - taps) / factor + 1`.
        let parent_needs = |child: usize, taps: usize, factor: usize| factor * (child - 1) + taps;
        let mut need = MIN_BAND_SAMPLES;
        for level in (0..self.max_level).rev() {
            need = parent_needs(need, BINARY_TAPS, 2).max(MIN_BAND_SAMPLES);
            if level >= 1 {
                need = need.max(parent_needs(MIN_BAND_SAMPLES, TERNARY_TAPS, 3));
            }
        }
        need
    }

    /// Kurtogram of `samples` (mean removed first).
    pub fn run(&self, samples: &[f64], sample_rate: SampleRate) -> Result<Kurtogram, DspError> {
        let scan = super::envelope::check_record(samples)?;
        let min_samples = self.min_samples();
        if samples.len() < min_samples {
            return Err(DspError::TooShortForKurtogram {
                samples: samples.len(),
                max_level: self.max_level,
                min_samples,
            });
        }
        let fs = sample_rate.hz();
        // Kurtosis is scale-free; dividing by a power of two near the largest sample (exact) keeps fourth powers of
        // any finite record from overflowing or underflowing.
        let inverse_scale = 1.0 / super::envelope::power_of_two_scale(scan.max_abs);
        let mean = samples.iter().map(|x| x * inverse_scale).sum::<f64>() / samples.len() as f64;
        let centred: Vec<f64> = samples.iter().map(|x| x * inverse_scale - mean).collect();

        // Level 0 is the whole band's complex envelope (the analytic signal), so that every row is the same estimator
        // on a complex band signal; the real record's kurtosis would be 1.5 times larger for the same impulses and
        // make the whole band win by construction.
        let whole_band = analytic_signal(&centred)?;
        let mut levels =
            vec![KurtogramLevel { level: 0.0, bandwidth_hz: fs / 2.0, kurtosis: vec![complex_kurtosis(&whole_band)] }];
        drop(whole_band);
        let mut nodes: Vec<Vec<Complex64>> = vec![centred.iter().map(|&x| Complex64::new(x, 0.0)).collect()];
        drop(centred);
        let mut band = Vec::new();
        for level in 1..=self.max_level {
            let mut children = Vec::with_capacity(2 * nodes.len());
            for node in &nodes {
                let mut lower = Vec::new();
                filter_decimate(node, &self.binary[0], 2, &mut lower);
                let mut upper = Vec::new();
                filter_decimate(node, &self.binary[1], 2, &mut upper);
                // Move the upper band from [-rate/2, 0] to [0, rate/2] so the next split sees the layout it expects.
                upper.iter_mut().skip(1).step_by(2).for_each(|v| *v = -*v);
                children.push(lower);
                children.push(upper);
            }
            nodes = children;
            let bandwidth_hz = fs / 2f64.powi(level as i32 + 1);
            levels.push(KurtogramLevel {
                level: level as f64,
                bandwidth_hz,
                kurtosis: nodes.iter().map(|n| complex_kurtosis(n)).collect(),
            });
            if level < self.max_level {
                let mut kurtosis = Vec::with_capacity(3 * nodes.len());
                for node in &nodes {
                    for filter in &self.ternary {
                        // Kurtosis only sees |y|, so the ternary bands need no frequency shift after decimation.
                        filter_decimate(node, filter, 3, &mut band);
                        kurtosis.push(complex_kurtosis(&band));
                    }
                }
                levels.push(KurtogramLevel {
                    level: level as f64 + 3f64.log2() - 1.0,
                    bandwidth_hz: bandwidth_hz / 3.0,
                    kurtosis,
                });
            }
        }

        let mut best =
            KurtogramBand { level: 0.0, centre_hz: fs / 4.0, bandwidth_hz: fs / 2.0, kurtosis: f64::NEG_INFINITY };
        for row in &levels {
            for (i, &k) in row.kurtosis.iter().enumerate() {
                if k > best.kurtosis {
                    best = KurtogramBand {
                        level: row.level,
                        centre_hz: (i as f64 + 0.5) * row.bandwidth_hz,
                        bandwidth_hz: row.bandwidth_hz,
                        kurtosis: k,
                    };
                }
            }
        }
        Ok(Kurtogram { levels, best })
    }
}

/// Hamming-windowed sinc low-pass with its -6 dB point at `half_width` cycles per sample and unit gain at 0 Hz.
fn low_pass(taps: usize, half_width: f64) -> Vec<f64> {
    let centre = (taps - 1) as f64 / 2.0;
    let mut h: Vec<f64> = (0..taps)
        .map(|t| {
            let u = t as f64 - centre;
            let sinc = if u == 0.0 {
                2.0 * half_width
            } else {
                (std::f64::consts::TAU * half_width * u).sin() / (std::f64::consts::PI * u)
            };
            let window = 0.54 - 0.46 * (std::f64::consts::TAU * t as f64 / (taps - 1) as f64).cos();
            sinc * window
        })
        .collect();
    let dc: f64 = h.iter().sum();
    h.iter_mut().for_each(|v| *v /= dc);
    h
}

/// `h[t] e^{2 pi i f t}` for `t` measured from the filter's centre, returned time-reversed.
fn modulate(h: &[f64], frequency: f64) -> Vec<Complex64> {
    let centre = (h.len() - 1) as f64 / 2.0;
    let mut out: Vec<Complex64> = h
        .iter()
        .enumerate()
        .map(|(t, &v)| Complex64::from_polar(v, std::f64::consts::TAU * frequency * (t as f64 - centre)))
        .collect();
    out.reverse();
    out
}

/// Valid-mode filtering by the time-reversed filter `reversed`, keeping every `factor`-th output.
///
/// Loops taps outside and outputs inside, over blocks of outputs that stay in L1: each output's sum is then spread
/// over independent accumulators instead of one chain of dependent additions per output, which is what bounds the
/// obvious output-outer loop.
fn filter_decimate(x: &[Complex64], reversed: &[Complex64], factor: usize, out: &mut Vec<Complex64>) {
    const BLOCK: usize = 128;
    out.clear();
    let taps = reversed.len();
    if x.len() < taps {
        return;
    }
    let outputs = (x.len() - taps) / factor + 1;
    out.resize(outputs, Complex64::new(0.0, 0.0));
    for (block_index, block) in out.chunks_mut(BLOCK).enumerate() {
        let first = block_index * BLOCK * factor;
        for (u, h) in reversed.iter().enumerate() {
            let inputs = x[first + u..].iter().step_by(factor);
            for (y, v) in block.iter_mut().zip(inputs) {
                y.re += h.re * v.re - h.im * v.im;
                y.im += h.re * v.im + h.im * v.re;
            }
        }
    }
}

fn complex_kurtosis(y: &[Complex64]) -> f64 {
    if y.is_empty() {
        return 0.0;
    }
    let m = y.len() as f64;
    let mean = y.iter().sum::<Complex64>() / m;
    let (mut m2, mut m4) = (0.0, 0.0);
    for v in y {
        let p = (v - mean).norm_sqr();
        m2 += p;
        m4 += p * p;
    }
    m2 /= m;
    m4 /= m;
    if m2 == 0.0 {
        0.0
    } else {
        m4 / (m2 * m2) - 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_tile_zero_to_nyquist() {
        let fs = 12_000.0;
        let rate = SampleRate::new(fs).unwrap();
        let checked = KurtogramParams::new(4).check().unwrap();
        let x: Vec<f64> = (0..checked.min_samples()).map(|t| ((t * 7919) % 101) as f64).collect();
        let kurtogram = checked.run(&x, rate).unwrap();
        let levels: Vec<f64> = kurtogram.levels.iter().map(|r| r.level).collect();
        let expected = [0.0, 1.0, 1.585, 2.0, 2.585, 3.0, 3.585, 4.0];
        assert_eq!(levels.len(), expected.len());
        for (got, want) in levels.iter().zip(expected) {
            assert!((got - want).abs() < 1e-3, "levels {levels:?}");
        }
        for row in &kurtogram.levels {
            let covered = row.bandwidth_hz * row.kurtosis.len() as f64;
            assert!((covered - fs / 2.0).abs() < 1e-9, "level {} covers {covered} Hz", row.level);
        }
    }

    #[test]
    fn split_filters_pass_their_band_and_stop_the_rest() {
        // Gain of each split filter for complex tones (valid-mode output of a tone is the tone times |H(f)|): flat
        // over its nominal band, edges included, and below 1 % once past its pass band plus the window's transition.
        let checked = KurtogramParams::default().check().unwrap();
        let gain = |h: &[Complex64], f: f64| {
            let x: Vec<Complex64> =
                (0..400).map(|t| Complex64::from_polar(1.0, std::f64::consts::TAU * f * t as f64)).collect();
            let mut y = Vec::new();
            filter_decimate(&x, h, 1, &mut y);
            y.iter().map(|v| v.norm()).sum::<f64>() / y.len() as f64
        };
        let binary =
            checked.binary.iter().zip([1.0 / 8.0, 3.0 / 8.0]).map(|(h, c)| (h, c, 1.0 / 8.0, PASS_BAND_SPAN / 4.0));
        let ternary = checked
            .ternary
            .iter()
            .zip([1.0 / 12.0, 3.0 / 12.0, 5.0 / 12.0])
            .map(|(h, c)| (h, c, 1.0 / 12.0, PASS_BAND_SPAN / 6.0));
        for (h, centre, nominal_half, pass_half) in binary.chain(ternary) {
            for step in 0..=20 {
                let f = centre + nominal_half * (step as f64 / 10.0 - 1.0);
                let g = gain(h, f);
                assert!((g - 1.0).abs() < 1e-2, "filter centred at {centre}: gain {g} at {f} inside its band");
            }
            let stop_from = pass_half + 0.06;
            for step in 0..=20 {
                let f = centre + stop_from + (1.0 - 2.0 * stop_from) * step as f64 / 20.0;
                let g = gain(h, f);
                assert!(g < 1e-2, "filter centred at {centre}: gain {g} at {f} in its stop band");
            }
        }
    }

    #[test]
    fn params_are_checked() {
        assert!(matches!(KurtogramParams::new(0).check(), Err(DspError::InvalidKurtogramParam { value: 0, .. })));
        assert!(KurtogramParams::new(21).check().is_err());
        let checked = KurtogramParams::new(3).check().unwrap();
        let short = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0];
        let rate = SampleRate::new(1000.0).unwrap();
        assert!(matches!(checked.run(&short, rate), Err(DspError::TooShortForKurtogram { max_level: 3, .. })));
        let just_enough: Vec<f64> = (0..checked.min_samples()).map(|t| (t as f64 * 0.37).sin()).collect();
        assert!(checked.run(&just_enough, rate).is_ok());
        assert!(checked.run(&just_enough[1..], rate).is_err());
    }
}
