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
//! Filter bank: every band signal (node) is complex and centred: its nominal band is `[-rate / 4, rate / 4]` of its
//! own sample rate. The root is the analytic signal of the record shifted down by `fs / 4` (so `[0, fs / 2]` maps
//! onto `[-fs / 4, fs / 4]`, with no negative frequencies to leak in). A node is split in two by shifting each half's
//! centre (`-rate / 8`, `+rate / 8`) to 0, low-pass filtering (Hamming-windowed sinc, [`BINARY_TAPS`] real taps) and
//! decimating by 2; a ternary split shifts the centres `-rate / 6`, `0`, `+rate / 6` to 0, filters with a
//! [`TERNARY_TAPS`]-tap low-pass and decimates by 3. Shifting first and filtering with real taps does what a complex
//! band-pass filter followed by a shift would, with half the arithmetic per tap. The pass bands are wider than the
//! nominal bands (see [`PASS_BAND_SPAN`]), so neighbouring bands overlap: the kurtogram ranks bands, it is not a
//! perfect-reconstruction bank.
//! Filtering is in "valid" mode (no output that reaches before the start of the input), so no start-up transient
//! enters a kurtosis.
//!
//! Kurtosis of a band signal `y` is the spectral kurtosis `E|y|^4 / (E|y|^2)^2 - 2` of a complex signal (0 for
//! circular Gaussian noise, -1 for a pure tone, large for sparse impacts); level 0 is the analytic signal of the whole
//! band, so all rows use that one estimator. The band signal's own mean is not removed: in a centred band it is the
//! component at the band's centre frequency, which belongs to the band (the record's mean is removed first). A band
//! with no energy has kurtosis 0.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::analytic::analytic_signal;
use super::error::DspError;
use super::record::{check_record, power_of_two_scale};
use crate::domain::SampleRate;

/// Taps of the binary split filters.
const BINARY_TAPS: usize = 33;
/// Taps of the ternary split filters: the pass band is 2/3 as wide, so the filter is 3/2 as long.
const TERNARY_TAPS: usize = 49;
/// Width of each split filter's pass band (-6 dB to -6 dB) as a fraction of the decimated rate. Above the nominal
/// 1/2, so a component at a band edge (3 kHz at 12 kHz is an edge at every level) passes both neighbours at nearly
/// full gain instead of being halved between them; below 1, so no part of a band aliases onto itself when decimated.
/// Antoni's 2007 filters use the same proportion.
const PASS_BAND_SPAN: f64 = 0.8;
/// Fewest samples a band signal of the deepest level may have: fewer make the kurtosis estimate too noisy to rank
/// bands by (its spread on Gaussian noise is roughly `sqrt(8 / m)` for `m` samples).
const MIN_BAND_SAMPLES: usize = 64;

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

    pub fn check(self) -> Result<KurtogramValidParams, DspError> {
        if !(1..=Self::MAX_LEVEL).contains(&self.max_level) {
            return Err(DspError::InvalidKurtogramParam {
                field: "max_level",
                expected: "between 1 and 20",
                value: self.max_level,
            });
        }
        Ok(KurtogramValidParams {
            max_level: self.max_level,
            binary: low_pass(BINARY_TAPS, PASS_BAND_SPAN / 4.0),
            ternary: low_pass(TERNARY_TAPS, PASS_BAND_SPAN / 6.0),
            binary_shifts: [shift_table(-1.0 / 8.0, 8), shift_table(1.0 / 8.0, 8)],
            ternary_shifts: [Some(shift_table(-1.0 / 6.0, 6)), None, Some(shift_table(1.0 / 6.0, 6))],
        })
    }
}

/// Checked kurtogram settings with the filter bank built; [`KurtogramValidParams::run`] makes the [`Kurtogram`] of a
/// record.
#[derive(Debug, Clone, PartialEq)]
pub struct KurtogramValidParams {
    max_level: usize,
    /// Real, symmetric low-pass of the binary splits.
    binary: Vec<f64>,
    /// Real, symmetric low-pass of the ternary splits.
    ternary: Vec<f64>,
    /// One period of the shifts that bring the lower and upper half of a node to 0 Hz.
    binary_shifts: [Vec<Complex64>; 2],
    /// The same for the three thirds (the middle third is already centred).
    ternary_shifts: [Option<Vec<Complex64>>; 3],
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

impl KurtogramValidParams {
    /// Shortest record this kurtogram accepts: every band of the deepest binary and ternary levels must keep at
    /// least `MIN_BAND_SAMPLES` (64) samples after valid-mode filtering and decimation.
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
        let scan = check_record(samples)?;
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
        let inverse_scale = 1.0 / power_of_two_scale(scan.max_abs);
        let mean = samples.iter().map(|x| x * inverse_scale).sum::<f64>() / samples.len() as f64;
        let centred: Vec<f64> = samples.iter().map(|x| x * inverse_scale - mean).collect();

        // Level 0 is the whole band's complex envelope (the analytic signal), so that every row is the same estimator
        // on a complex band signal; the real record's kurtosis would be 1.5 times larger for the same impulses and
        // make the whole band win by construction.
        let root = analytic_signal(&centred)?;
        drop(centred);
        let levels = self.levels(root, fs);
        let best = most_impulsive(&levels, fs);
        Ok(Kurtogram { levels, best })
    }

    /// Every row of the tree below the analytic signal `root` of a record at `fs`, level 0 first.
    fn levels(&self, mut root: Vec<Complex64>, fs: f64) -> Vec<KurtogramLevel> {
        let levels_0 = KurtogramLevel { level: 0.0, bandwidth_hz: fs / 2.0, kurtosis: vec![complex_kurtosis(&root)] };
        let mut levels = vec![levels_0];
        let quarter_down = shift_table(1.0 / 4.0, 4);
        root.iter_mut().zip(quarter_down.iter().cycle()).for_each(|(v, s)| *v *= s);
        let mut nodes: Vec<Vec<Complex64>> = vec![root];
        let (mut phases, mut band) = (Vec::new(), Vec::new());
        for level in 1..=self.max_level {
            let mut children = Vec::with_capacity(2 * nodes.len());
            for node in &nodes {
                for shift in &self.binary_shifts {
                    let mut child = Vec::new();
                    shift_filter_decimate(node, Some(shift), &self.binary, 2, &mut phases, &mut child);
                    children.push(child);
                }
            }
            nodes = children;
            #[allow(clippy::cast_possible_truncation, reason = "level <= KurtogramParams::MAX_LEVEL (20)")]
            let bandwidth_hz = fs / 2f64.powi(level as i32 + 1);
            levels.push(KurtogramLevel {
                level: level as f64,
                bandwidth_hz,
                kurtosis: nodes.iter().map(|n| complex_kurtosis(n)).collect(),
            });
            if level < self.max_level {
                let mut kurtosis = Vec::with_capacity(3 * nodes.len());
                for node in &nodes {
                    for shift in &self.ternary_shifts {
                        shift_filter_decimate(node, shift.as_deref(), &self.ternary, 3, &mut phases, &mut band);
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
        levels
    }
}

/// The band of highest kurtosis of the rows (the coarsest, then lowest, one on ties).
fn most_impulsive(levels: &[KurtogramLevel], fs: f64) -> KurtogramBand {
    let mut best =
        KurtogramBand { level: 0.0, centre_hz: fs / 4.0, bandwidth_hz: fs / 2.0, kurtosis: f64::NEG_INFINITY };
    for row in levels {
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
    best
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

/// One period (`period` samples) of `e^{-2 pi i f m}`: multiplying by it moves frequency `f` (cycles per sample) to 0.
/// `f * period` must be an integer.
fn shift_table(frequency: f64, period: usize) -> Vec<Complex64> {
    (0..period).map(|m| Complex64::from_polar(1.0, -std::f64::consts::TAU * frequency * m as f64)).collect()
}

/// Shift `x` by the periodic table `shift` (none: already centred), filter by the real `taps` in valid mode (no
/// output reaching before the input's start) and keep every `factor`-th output, into `out`. `phases` is scratch.
///
/// Polyphase form: with `x_r[k] = x[factor k + r]`, output `j` is `sum over r, q of taps[factor q + r] x_r[j + q]`,
/// so every tap is one contiguous multiply-add over a block of outputs (which the compiler vectorises) instead of a
/// strided gather, and blocks of outputs stay in L1 while all taps pass over them.
fn shift_filter_decimate(
    x: &[Complex64],
    shift: Option<&[Complex64]>,
    taps: &[f64],
    factor: usize,
    phases: &mut Vec<Vec<Complex64>>,
    out: &mut Vec<Complex64>,
) {
    const BLOCK: usize = 256;
    out.clear();
    if x.len() < taps.len() {
        return;
    }
    let outputs = (x.len() - taps.len()) / factor + 1;
    phases.resize_with(factor, Vec::new);
    for (r, phase) in phases.iter_mut().enumerate() {
        phase.clear();
        match shift {
            Some(table) => {
                // Sample `factor k + r` takes entry `(factor k + r) mod period` of the table, a cycle of its own.
                let period = table.len();
                let cycle: Vec<Complex64> = (0..period).map(|k| table[(factor * k + r) % period]).collect();
                phase.extend(x[r..].iter().step_by(factor).zip(cycle.iter().cycle()).map(|(v, s)| v * s));
            }
            None => phase.extend(x.iter().skip(r).step_by(factor)),
        }
    }
    out.resize(outputs, Complex64::new(0.0, 0.0));
    for (block_index, block) in out.chunks_mut(BLOCK).enumerate() {
        let first = block_index * BLOCK;
        for (t, &h) in taps.iter().enumerate() {
            let (q, r) = (t / factor, t % factor);
            let inputs = &phases[r][first + q..first + q + block.len()];
            for (y, v) in block.iter_mut().zip(inputs) {
                y.re += h * v.re;
                y.im += h * v.im;
            }
        }
    }
}

fn complex_kurtosis(y: &[Complex64]) -> f64 {
    if y.is_empty() {
        return 0.0;
    }
    let m = y.len() as f64;
    let (mut m2, mut m4) = (0.0, 0.0);
    for v in y {
        let p = v.norm_sqr();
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
    fn low_passes_are_flat_over_their_band_and_stop_the_rest() {
        // Gain for complex tones (valid-mode output of a tone is the tone times |H(f)|): flat over the nominal band,
        // edges included, and below 1 % once past the pass band plus the window's transition.
        let checked = KurtogramParams::default().check().unwrap();
        let gain = |h: &[f64], f: f64| {
            let x: Vec<Complex64> =
                (0..400).map(|t| Complex64::from_polar(1.0, std::f64::consts::TAU * f * t as f64)).collect();
            let mut y = Vec::new();
            shift_filter_decimate(&x, None, h, 1, &mut Vec::new(), &mut y);
            y.iter().map(|v| v.norm()).sum::<f64>() / y.len() as f64
        };
        for (h, nominal_half, pass_half) in
            [(&checked.binary, 1.0 / 8.0, PASS_BAND_SPAN / 4.0), (&checked.ternary, 1.0 / 12.0, PASS_BAND_SPAN / 6.0)]
        {
            for step in 0..=20 {
                let f = nominal_half * (step as f64 / 10.0 - 1.0);
                let g = gain(h, f);
                assert!((g - 1.0).abs() < 1e-2, "{} taps: gain {g} at {f} inside the band", h.len());
            }
            let stop_from = pass_half + 0.06;
            for step in 0..=20 {
                let f = stop_from + (1.0 - 2.0 * stop_from) * step as f64 / 20.0;
                let g = gain(h, f);
                assert!(g < 1e-2, "{} taps: gain {g} at {f} in the stop band", h.len());
            }
        }
    }

    #[test]
    fn a_tone_lights_its_own_band_at_every_level() {
        // A strong tone has a constant envelope (kurtosis -1) in the band that holds it; bands two or more away see
        // only the weak noise (kurtosis about 0). This checks where the tree puts every band.
        let fs = 12_000.0;
        let tone_hz = 2_062.5;
        let mut state = 12345_u64;
        let x: Vec<f64> = (0..40_000)
            .map(|t| {
                // A small LCG: any broadband perturbation will do; keeps the test free of RNG plumbing.
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                (std::f64::consts::TAU * tone_hz * t as f64 / fs).cos() + 0.03 * noise
            })
            .collect();
        let kurtogram = KurtogramParams::new(4).check().unwrap().run(&x, SampleRate::new(fs).unwrap()).unwrap();
        for row in &kurtogram.levels[1..] {
            let own = (tone_hz / row.bandwidth_hz) as usize;
            assert!(row.kurtosis[own] < -0.9, "level {}: band {own} has kurtosis {}", row.level, row.kurtosis[own]);
            for (i, &k) in row.kurtosis.iter().enumerate() {
                if i.abs_diff(own) >= 2 {
                    assert!(k > -0.5, "level {}: band {i}, far from the tone, has kurtosis {k}", row.level);
                }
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
