//! The machine's healthy baseline: how far a stretch of vibration has left the healthy recordings, whatever a
//! classifier makes of it.
//!
//! Each frame (`frame_s`, 0.125 s by default) of a record gets eight **shape** features, all invariant to the
//! sensor's gain: excess kurtosis, log crest factor, excess kurtosis of the Hilbert envelope, and the log fraction of
//! the power in five octave bands below Nyquist (at 12 kHz: 0-375, 375-750, 750-1500, 1500-3000, 3000-6000 Hz). The
//! **level** (log RMS) is computed apart. A plant changes sensors and gains, so the verdict rests on shape only; a
//! level change is reported beside it (`level_deviation`, `level_abnormal`), never folded in.
//!
//! Fitting ([`BaselineValidParams::fit`]) takes the healthy recordings as recorded: per feature the median and the
//! MAD (x 1.4826, floored at [`MIN_SPREAD`]) of the frames, pooled over every recording and speed. A frame's
//! deviation is the RMS of its eight robust z-scores; a window's is the mean of its frames' deviations (a window
//! shorter than a frame is one frame).
//!
//! The threshold is calibrated on held-out healthy frames by cross-fitting: the frames are split into
//! `blocks` folds (one per recording when there are at least `blocks` recordings, else contiguous stretches of
//! time, so each fold is held out from statistics that never saw its stretch), every fold's frames are scored
//! against statistics fitted on the others, and the threshold is `margin` times the largest held-out deviation.
//! The rule aims at a per-frame false-alarm rate of at most [`BaselineValidParams::false_alarm_target`]: no held-out
//! frame of the calibration exceeds the threshold by construction, and the margin covers the between-fold spread
//! the folds did not see. The level threshold is the same rule applied to the held-out frames' |level z|.
//!
//! Speeds: the statistics are pooled over the healthy recordings' speeds (stored as a range); a record outside
//! that range (10 % margin) is diagnosed with a warning, because a machine's healthy shape moves with speed.

use std::fmt;
use std::str::FromStr;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::dsp::{DspError, FftPlanCache};

/// Smallest spread (scaled MAD) a feature may have: a feature constant over the healthy frames would otherwise
/// turn any rounding into an infinite z-score.
pub const MIN_SPREAD: f64 = 1e-3;
/// Octave bands of the shape features: the top one ends at Nyquist, each below is half as wide.
pub const OCTAVE_BANDS: usize = 5;
/// Features a [`BaselineScore`] lists as deviating most.
pub const TOP_FEATURES: usize = 3;

/// Errors from fitting a baseline or scoring a record with it.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    #[error("baseline setting {name} is {value}: {reason}")]
    Setting { name: &'static str, value: f64, reason: &'static str },
    #[error("the healthy recordings give {frames} frames of {frame_s} s with signal, fewer than the {needed} needed")]
    TooFewFrames { frames: usize, frame_s: f64, needed: usize },
    #[error("healthy recording {name} is at {found_hz} Hz but the others are at {expected_hz} Hz")]
    MixedRates { name: String, found_hz: f64, expected_hz: f64 },
    #[error("healthy recording {name}: {source}")]
    Signal { name: String, source: DspError },
}

/// Unchecked settings of the baseline fit; [`BaselineParams::check`] makes the [`BaselineValidParams`] that fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselineParams {
    /// Length of one frame, seconds.
    pub frame_s: f64,
    /// Folds of the cross-fitted calibration.
    pub blocks: usize,
    /// Threshold = margin x the largest held-out deviation.
    pub margin: f64,
    /// The per-frame false-alarm rate the rule aims at, written into the model.
    pub false_alarm_target: f64,
}

impl Default for BaselineParams {
    /// 0.125 s frames, 5 folds, margin 1.25, target 2 % (`docs/results.md` measures the alternatives).
    fn default() -> Self {
        Self { frame_s: 0.125, blocks: 5, margin: 1.25, false_alarm_target: 0.02 }
    }
}

impl BaselineParams {
    pub fn check(&self) -> Result<BaselineValidParams, BaselineError> {
        let setting = |name, value, reason| Err(BaselineError::Setting { name, value, reason });
        if !(self.frame_s.is_finite() && self.frame_s > 0.0 && self.frame_s <= 60.0) {
            return setting("frame_s", self.frame_s, "must be a positive number of seconds up to 60");
        }
        if self.blocks < 2 {
            return setting("blocks", self.blocks as f64, "cross-fitting needs at least 2 folds");
        }
        if !(self.margin.is_finite() && self.margin >= 1.0) {
            return setting("margin", self.margin, "must be at least 1");
        }
        if !(self.false_alarm_target > 0.0 && self.false_alarm_target < 1.0) {
            return setting("false_alarm_target", self.false_alarm_target, "must lie between 0 and 1");
        }
        Ok(BaselineValidParams { params: *self })
    }
}

/// Checked settings of the baseline fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselineValidParams {
    params: BaselineParams,
}

/// One healthy recording (or stretch of one) as recorded, at the model's analysis rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthyRecording<'a> {
    /// Names the recording in errors.
    pub name: &'a str,
    pub samples: &'a [f64],
    pub sample_rate: SampleRate,
    pub shaft: ShaftSpeed,
}

/// Robust location and spread of one feature over the healthy frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureStatistic {
    pub name: String,
    pub median: f64,
    /// 1.4826 x the median absolute deviation, at least [`MIN_SPREAD`].
    pub spread: f64,
}

impl FeatureStatistic {
    fn z(&self, value: f64) -> f64 {
        (value - self.median) / self.spread
    }
}

/// How the threshold was calibrated, stored so a reader of the model can judge it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineCalibration {
    /// `"recordings"` (one fold per healthy recording) or `"time_blocks"` (contiguous stretches).
    pub folds_over: String,
    pub folds: usize,
    pub held_out_frames: usize,
    pub max_held_out_deviation: f64,
    pub max_held_out_level_deviation: f64,
    pub margin: f64,
    pub false_alarm_target: f64,
}

/// The healthy baseline a model carries (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthyBaseline {
    pub frame_s: f64,
    /// The rate the features were computed at; the band edges are in Hz of this rate.
    pub sample_rate_hz: f64,
    /// `OCTAVE_BANDS + 1` edges, from 0 to Nyquist.
    pub band_edges_hz: Vec<f64>,
    /// The shape features' statistics, in [`FrameFeatures::shape`] order.
    pub shape: Vec<FeatureStatistic>,
    /// Log RMS.
    pub level: FeatureStatistic,
    pub threshold: f64,
    pub level_threshold: f64,
    pub recordings: usize,
    pub frames: usize,
    /// `[low, high]` of the healthy recordings' speeds.
    pub shaft_speed_rpm_range: [f64; 2],
    pub calibration: BaselineCalibration,
}

/// One frame's features.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFeatures {
    /// Kurtosis, log crest factor, envelope kurtosis, then the octave bands' log power fractions, lowest first.
    pub shape: Vec<f64>,
    pub log_rms: f64,
}

/// Names of the shape features for bands with these edges.
fn shape_names(edges: &[f64]) -> Vec<String> {
    let mut names = vec!["kurtosis".to_string(), "log_crest_factor".to_string(), "envelope_kurtosis".to_string()];
    names.extend(edges.windows(2).map(|e| format!("log_power_fraction_{:.0}_{:.0}_hz", e[0], e[1])));
    names
}

/// Octave band edges from 0 to Nyquist.
fn octave_edges(rate: SampleRate) -> Vec<f64> {
    let nyquist = rate.nyquist_hz();
    let mut edges = vec![0.0];
    edges.extend((0..OCTAVE_BANDS).rev().map(|k| nyquist / f64::from(1u32 << k)));
    edges
}

/// Excess kurtosis (the biased moment estimate) of `x` about its mean; 0 for a constant.
fn excess_kurtosis(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let (m2, m4) = x.iter().fold((0.0, 0.0), |(m2, m4), v| {
        let d = (v - mean) * (v - mean);
        (m2 + d, m4 + d * d)
    });
    let (m2, m4) = (m2 / n, m4 / n);
    if m2 > 0.0 {
        m4 / (m2 * m2) - 3.0
    } else {
        0.0
    }
}

/// The features of one frame at `rate`; `None` for a frame without signal (constant).
pub fn frame_features(frame: &[f64], rate: SampleRate, edges: &[f64]) -> Result<Option<FrameFeatures>, DspError> {
    let n = frame.len();
    if n < 4 {
        return Ok(None);
    }
    let mean = frame.iter().sum::<f64>() / n as f64;
    let mut centred: Vec<f64> = frame.iter().map(|v| v - mean).collect();
    let power = centred.iter().map(|v| v * v).sum::<f64>();
    let rms = (power / n as f64).sqrt();
    let peak = centred.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(rms > 0.0 && rms.is_finite()) {
        return Ok(None);
    }
    let envelope = crate::dsp::envelope(&centred)?;
    let mut shape = vec![excess_kurtosis(&centred), (peak / rms).ln(), excess_kurtosis(&envelope)];
    shape.extend(band_log_fractions(&mut centred, rate, edges));
    Ok(Some(FrameFeatures { shape, log_rms: rms.ln() }))
}

/// Log fraction of the power in each band `[edges[i], edges[i+1])` (the last band includes Nyquist). Overwrites
/// `centred` (the FFT's scratch).
fn band_log_fractions(centred: &mut [f64], rate: SampleRate, edges: &[f64]) -> Vec<f64> {
    let n = centred.len();
    let fft = FftPlanCache::global().real_forward(n);
    let mut spectrum = fft.make_output_vec();
    if fft.process(centred, &mut spectrum).is_err() {
        spectrum.iter_mut().for_each(|c| *c = Complex64::new(0.0, 0.0));
    }
    let bin_hz = rate.hz() / n as f64;
    let mut bands = vec![0.0; edges.len() - 1];
    let mut total = 0.0;
    for (k, c) in spectrum.iter().enumerate() {
        let p = c.norm_sqr();
        total += p;
        let f = k as f64 * bin_hz;
        let band = edges.windows(2).position(|e| f >= e[0] && f < e[1]).unwrap_or(bands.len() - 1);
        bands[band] += p;
    }
    bands.iter().map(|p| (p / total + 1e-12).ln()).collect()
}

/// Median of `values` (not empty).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Median and scaled MAD of `values`.
fn robust(name: String, mut values: Vec<f64>) -> FeatureStatistic {
    let med = median(&mut values);
    let mut deviations: Vec<f64> = values.iter().map(|v| (v - med).abs()).collect();
    let spread = (1.4826 * median(&mut deviations)).max(MIN_SPREAD);
    FeatureStatistic { name, median: med, spread }
}

/// Statistics of `frames`, feature by feature.
fn statistics(frames: &[&FrameFeatures], names: &[String]) -> (Vec<FeatureStatistic>, FeatureStatistic) {
    let shape =
        names.iter().enumerate().map(|(i, name)| robust(name.clone(), frames.iter().map(|f| f.shape[i]).collect()));
    let level = robust("log_rms".to_string(), frames.iter().map(|f| f.log_rms).collect());
    (shape.collect(), level)
}

/// RMS of the shape z-scores of `frame`.
fn deviation(shape: &[FeatureStatistic], frame: &FrameFeatures) -> f64 {
    let sum: f64 = shape.iter().zip(&frame.shape).map(|(s, &v)| s.z(v).powi(2)).sum();
    (sum / shape.len() as f64).sqrt()
}

/// The frames of `samples`, `frame_len` samples each (the whole of `samples` when shorter than one frame).
fn frames_of(samples: &[f64], frame_len: usize) -> impl Iterator<Item = &[f64]> {
    let len = if samples.len() < frame_len { samples.len().max(1) } else { frame_len.max(1) };
    samples.chunks_exact(len)
}

#[allow(clippy::cast_possible_truncation, reason = "frame_s is at most 60 s and rates at most 10 MHz")]
fn frame_len(frame_s: f64, rate: SampleRate) -> usize {
    (frame_s * rate.hz()).round() as usize
}

impl BaselineValidParams {
    pub fn params(&self) -> BaselineParams {
        self.params
    }

    /// Fit the baseline of `recordings` (module docs).
    pub fn fit(&self, recordings: &[HealthyRecording<'_>]) -> Result<HealthyBaseline, BaselineError> {
        let p = self.params;
        let needed = 2 * p.blocks;
        let Some(first) = recordings.first() else {
            return Err(BaselineError::TooFewFrames { frames: 0, frame_s: p.frame_s, needed });
        };
        let rate = first.sample_rate;
        let edges = octave_edges(rate);
        let names = shape_names(&edges);
        // Frames in recording order, each with its recording's index.
        let mut frames: Vec<(usize, FrameFeatures)> = Vec::new();
        for (index, recording) in recordings.iter().enumerate() {
            if (recording.sample_rate.hz() - rate.hz()).abs() > 1e-9 * rate.hz() {
                let name = recording.name.to_string();
                return Err(BaselineError::MixedRates {
                    name,
                    found_hz: recording.sample_rate.hz(),
                    expected_hz: rate.hz(),
                });
            }
            for frame in frames_of(recording.samples, frame_len(p.frame_s, rate)) {
                let signal = |source| BaselineError::Signal { name: recording.name.to_string(), source };
                if let Some(features) = frame_features(frame, rate, &edges).map_err(signal)? {
                    frames.push((index, features));
                }
            }
        }
        if frames.len() < needed {
            return Err(BaselineError::TooFewFrames { frames: frames.len(), frame_s: p.frame_s, needed });
        }
        let by_recording = recordings.len() >= p.blocks;
        let fold_of = |i: usize, recording: usize| {
            if by_recording {
                recording
            } else {
                i * p.blocks / frames.len()
            }
        };
        let folds = if by_recording { recordings.len() } else { p.blocks };
        let (mut max_dev, mut max_level) = (0.0f64, 0.0f64);
        for fold in 0..folds {
            let rest: Vec<&FrameFeatures> =
                frames.iter().enumerate().filter(|(i, (r, _))| fold_of(*i, *r) != fold).map(|(_, (_, f))| f).collect();
            let (shape, level) = statistics(&rest, &names);
            for (_, (_, frame)) in frames.iter().enumerate().filter(|(i, (r, _))| fold_of(*i, *r) == fold) {
                max_dev = max_dev.max(deviation(&shape, frame));
                max_level = max_level.max(level.z(frame.log_rms).abs());
            }
        }
        let all: Vec<&FrameFeatures> = frames.iter().map(|(_, f)| f).collect();
        let (shape, level) = statistics(&all, &names);
        let rpm = |f: fn(f64, f64) -> f64, start| recordings.iter().map(|r| r.shaft.rpm()).fold(start, f);
        Ok(HealthyBaseline {
            frame_s: p.frame_s,
            sample_rate_hz: rate.hz(),
            band_edges_hz: edges,
            shape,
            level,
            threshold: p.margin * max_dev,
            level_threshold: p.margin * max_level,
            recordings: recordings.len(),
            frames: frames.len(),
            shaft_speed_rpm_range: [rpm(f64::min, f64::INFINITY), rpm(f64::max, 0.0)],
            calibration: BaselineCalibration {
                folds_over: if by_recording { "recordings" } else { "time_blocks" }.to_string(),
                folds,
                held_out_frames: frames.len(),
                max_held_out_deviation: max_dev,
                max_held_out_level_deviation: max_level,
                margin: p.margin,
                false_alarm_target: p.false_alarm_target,
            },
        })
    }
}

/// One feature's mean z-score over a stretch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureDeviation {
    pub feature: String,
    pub z: f64,
}

/// How far a window or record lies from the healthy baseline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineScore {
    /// Mean over the frames of the RMS of the shape z-scores.
    pub deviation: f64,
    pub threshold: f64,
    /// `deviation > threshold`: the verdict's input.
    pub abnormal: bool,
    /// Mean z-score of the log RMS (signed: positive = louder than healthy). Reported, not used by the verdict.
    pub level_deviation: f64,
    pub level_threshold: f64,
    pub level_abnormal: bool,
    pub frames: usize,
    /// The shape features whose mean |z| is largest, largest first.
    pub top_features: Vec<FeatureDeviation>,
}

/// Sums over frames that make a [`BaselineScore`]; windows' sums add into the record's.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DeviationSum {
    frames: usize,
    deviation: f64,
    level_z: f64,
    shape_z: Vec<f64>,
}

impl DeviationSum {
    pub fn add(&mut self, other: &DeviationSum) {
        self.frames += other.frames;
        self.deviation += other.deviation;
        self.level_z += other.level_z;
        self.shape_z.resize(other.shape_z.len().max(self.shape_z.len()), 0.0);
        self.shape_z.iter_mut().zip(&other.shape_z).for_each(|(a, b)| *a += b);
    }

    pub fn frames(&self) -> usize {
        self.frames
    }
}

impl HealthyBaseline {
    /// The sums of the frames of `samples` at `rate` (a stretch shorter than a frame is one frame); frames without
    /// signal are left out.
    pub fn sum(&self, samples: &[f64], rate: SampleRate) -> Result<DeviationSum, DspError> {
        let mut sum = DeviationSum { shape_z: vec![0.0; self.shape.len()], ..DeviationSum::default() };
        for frame in frames_of(samples, frame_len(self.frame_s, rate)) {
            let Some(features) = frame_features(frame, rate, &self.band_edges_hz)? else { continue };
            sum.frames += 1;
            sum.deviation += deviation(&self.shape, &features);
            sum.level_z += self.level.z(features.log_rms);
            sum.shape_z.iter_mut().zip(self.shape.iter().zip(&features.shape)).for_each(|(a, (s, &v))| *a += s.z(v));
        }
        Ok(sum)
    }

    /// The score of `sum`; `None` when it holds no frame with signal.
    pub fn score(&self, sum: &DeviationSum) -> Option<BaselineScore> {
        if sum.frames == 0 {
            return None;
        }
        let n = sum.frames as f64;
        let (deviation, level_deviation) = (sum.deviation / n, sum.level_z / n);
        let mut top: Vec<FeatureDeviation> = self
            .shape
            .iter()
            .zip(&sum.shape_z)
            .map(|(s, z)| FeatureDeviation { feature: s.name.clone(), z: z / n })
            .collect();
        top.sort_by(|a, b| b.z.abs().total_cmp(&a.z.abs()));
        top.truncate(TOP_FEATURES);
        Some(BaselineScore {
            deviation,
            threshold: self.threshold,
            abnormal: deviation > self.threshold,
            level_deviation,
            level_threshold: self.level_threshold,
            level_abnormal: level_deviation.abs() > self.level_threshold,
            frames: sum.frames,
            top_features: top,
        })
    }

    /// Whether a record at `rate` can be scored (the band edges are the fit's).
    pub fn fits_rate(&self, rate: SampleRate) -> bool {
        (rate.hz() - self.sample_rate_hz).abs() <= 1e-6 * self.sample_rate_hz
    }

    /// Whether `shaft` lies within the healthy recordings' speeds (10 % margin).
    pub fn covers_speed(&self, shaft: ShaftSpeed) -> bool {
        let [lo, hi] = self.shaft_speed_rpm_range;
        shaft.rpm() >= lo * 0.9 && shaft.rpm() <= hi * 1.1
    }

    /// Checks of a baseline read from a file.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |v: f64| v.is_finite();
        let stats_ok = self.shape.iter().chain([&self.level]).all(|s| finite(s.median) && s.spread >= MIN_SPREAD);
        if self.shape.len() != 3 + OCTAVE_BANDS || self.band_edges_hz.len() != OCTAVE_BANDS + 1 {
            return Err(format!("baseline has {} shape features, expected {}", self.shape.len(), 3 + OCTAVE_BANDS));
        }
        if !(stats_ok && self.frame_s > 0.0 && finite(self.frame_s) && SampleRate::new(self.sample_rate_hz).is_ok()) {
            return Err("baseline statistics, frame_s or sample_rate_hz are not finite positive numbers".to_string());
        }
        if !(self.threshold > 0.0 && finite(self.threshold) && self.level_threshold >= 0.0) {
            return Err(format!("baseline threshold {} is not a positive number", self.threshold));
        }
        Ok(())
    }
}

/// What a plant is told: one of the model's classes, or `abnormal` (the record left the healthy baseline and no
/// fault class is confident). Serialised as the class's name or `"abnormal"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Verdict {
    Class(FaultLabel),
    Abnormal,
}

/// A fault class is confident when the model gives it at least this probability (more than all others together).
pub const CONFIDENT_PROBABILITY: f64 = 0.5;

impl Verdict {
    /// The rule: a baseline-abnormal stretch whose label is healthy, or whose fault label has less than
    /// [`CONFIDENT_PROBABILITY`], is `abnormal`; otherwise the verdict is the label (a baseline-normal stretch that
    /// the model calls a fault keeps the fault: the lines can show a defect before the shape moves). Without a
    /// baseline (`abnormal = None`) the verdict is the label.
    pub fn of(label: FaultLabel, label_probability: f64, abnormal: Option<bool>) -> Verdict {
        let confident_fault = label != FaultLabel::Healthy && label_probability >= CONFIDENT_PROBABILITY;
        match abnormal {
            Some(true) if !confident_fault => Verdict::Abnormal,
            _ => Verdict::Class(label),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Class(label) => label.as_str(),
            Verdict::Abnormal => "abnormal",
        }
    }

    pub fn is_healthy(self) -> bool {
        self == Verdict::Class(FaultLabel::Healthy)
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<Verdict> for String {
    fn from(v: Verdict) -> String {
        v.as_str().to_string()
    }
}

impl FromStr for Verdict {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "abnormal" {
            return Ok(Verdict::Abnormal);
        }
        s.parse().map(Verdict::Class).map_err(|_| format!("'{s}' is neither a class nor \"abnormal\""))
    }
}

impl TryFrom<String> for Verdict {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn rate() -> SampleRate {
        SampleRate::new(12_000.0).unwrap()
    }

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n).map(|_| rng.random::<f64>() - 0.5 + (rng.random::<f64>() - 0.5)).collect()
    }

    /// Band powers by a naive DFT, the obviously right reference.
    fn naive_fractions(x: &[f64], fs: f64, edges: &[f64]) -> Vec<f64> {
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n as f64;
        let mut bands = vec![0.0; edges.len() - 1];
        let mut total = 0.0;
        for k in 0..=n / 2 {
            let (mut re, mut im) = (0.0, 0.0);
            for (t, v) in x.iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (k * t) as f64 / n as f64;
                re += (v - mean) * a.cos();
                im += (v - mean) * a.sin();
            }
            let p = re * re + im * im;
            total += p;
            let f = k as f64 * fs / n as f64;
            let b = edges.windows(2).position(|e| f >= e[0] && f < e[1]).unwrap_or(bands.len() - 1);
            bands[b] += p;
        }
        bands.iter().map(|p| (p / total + 1e-12).ln()).collect()
    }

    #[test]
    fn band_fractions_match_a_naive_dft_over_many_sizes() {
        let edges = octave_edges(rate());
        assert_eq!(edges, vec![0.0, 375.0, 750.0, 1500.0, 3000.0, 6000.0]);
        for (seed, n) in [5usize, 16, 33, 100, 255, 256, 999].into_iter().enumerate() {
            let x = noise(n, seed as u64);
            let fast = frame_features(&x, rate(), &edges).unwrap().unwrap();
            let slow = naive_fractions(&x, 12_000.0, &edges);
            for (a, b) in fast.shape[3..].iter().zip(&slow) {
                assert!((a - b).abs() < 1e-9, "n = {n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn shape_features_are_gain_invariant_and_level_is_not() {
        let x = noise(1500, 7);
        let edges = octave_edges(rate());
        let a = frame_features(&x, rate(), &edges).unwrap().unwrap();
        let loud: Vec<f64> = x.iter().map(|v| v * 360.0).collect();
        let b = frame_features(&loud, rate(), &edges).unwrap().unwrap();
        for (u, v) in a.shape.iter().zip(&b.shape) {
            assert!((u - v).abs() < 1e-9);
        }
        assert!((b.log_rms - a.log_rms - 360f64.ln()).abs() < 1e-9);
        assert!(frame_features(&[2.0; 100], rate(), &edges).unwrap().is_none());
    }

    #[test]
    fn kurtosis_of_a_gaussian_is_near_zero_and_of_impacts_large() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let gauss: Vec<f64> = (0..20_000)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
                (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
            })
            .collect();
        assert!(excess_kurtosis(&gauss).abs() < 0.15);
        let mut impacts = gauss.clone();
        for i in (0..impacts.len()).step_by(400) {
            impacts[i] += 30.0;
        }
        assert!(excess_kurtosis(&impacts) > 5.0);
    }

    fn fitted(seed: u64) -> (Vec<f64>, HealthyBaseline) {
        let healthy = noise(12_000 * 3, seed);
        let recording = HealthyRecording {
            name: "h",
            samples: &healthy,
            sample_rate: rate(),
            shaft: ShaftSpeed::from_rpm(1797.0).unwrap(),
        };
        let baseline = BaselineParams::default().check().unwrap().fit(&[recording]).unwrap();
        (healthy, baseline)
    }

    #[test]
    fn held_out_healthy_noise_is_normal_and_impacts_are_abnormal_at_any_gain() {
        let (_, baseline) = fitted(11);
        baseline.validate().unwrap();
        assert_eq!(baseline.frames, 24);
        assert_eq!(baseline.calibration.folds_over, "time_blocks");
        let other = noise(12_000, 12);
        let score = baseline.score(&baseline.sum(&other, rate()).unwrap()).unwrap();
        assert!(!score.abnormal, "{score:?}");
        assert_eq!(score.frames, 8);
        let mut faulty: Vec<f64> = other.iter().map(|v| v * 0.03).collect();
        for i in (0..faulty.len()).step_by(120) {
            for k in 0..20 {
                faulty[i + k] += 0.3 * (-(k as f64) / 4.0).exp() * (k as f64 * 1.6).sin();
            }
        }
        let score = baseline.score(&baseline.sum(&faulty, rate()).unwrap()).unwrap();
        assert!(score.abnormal, "{score:?}");
        assert!(score.level_deviation < -score.level_threshold, "quieter than healthy: {score:?}");
        assert_eq!(score.top_features.len(), TOP_FEATURES);
    }

    #[test]
    fn settings_are_checked() {
        let bad = [
            BaselineParams { frame_s: 0.0, ..BaselineParams::default() },
            BaselineParams { blocks: 1, ..BaselineParams::default() },
            BaselineParams { margin: 0.5, ..BaselineParams::default() },
            BaselineParams { false_alarm_target: 0.0, ..BaselineParams::default() },
        ];
        for params in bad {
            assert!(matches!(params.check(), Err(BaselineError::Setting { .. })), "{params:?}");
        }
        let short = noise(1000, 1);
        let recording = HealthyRecording {
            name: "h",
            samples: &short,
            sample_rate: rate(),
            shaft: ShaftSpeed::from_rpm(1797.0).unwrap(),
        };
        let err = BaselineParams::default().check().unwrap().fit(&[recording]).unwrap_err();
        assert!(matches!(err, BaselineError::TooFewFrames { frames: 1, needed: 10, .. }), "{err}");
    }

    #[test]
    fn the_verdict_rule() {
        use FaultLabel::{Healthy, InnerRace};
        assert_eq!(Verdict::of(Healthy, 0.9, Some(true)), Verdict::Abnormal);
        assert_eq!(Verdict::of(InnerRace, 0.4, Some(true)), Verdict::Abnormal);
        assert_eq!(Verdict::of(InnerRace, 0.6, Some(true)), Verdict::Class(InnerRace));
        assert_eq!(Verdict::of(InnerRace, 0.4, Some(false)), Verdict::Class(InnerRace));
        assert_eq!(Verdict::of(Healthy, 0.9, Some(false)), Verdict::Class(Healthy));
        assert_eq!(Verdict::of(Healthy, 0.9, None), Verdict::Class(Healthy));
        for v in [Verdict::Abnormal, Verdict::Class(InnerRace)] {
            let json = serde_json::to_string(&v).unwrap();
            assert_eq!(serde_json::from_str::<Verdict>(&json).unwrap(), v);
        }
        assert_eq!(serde_json::to_string(&Verdict::Abnormal).unwrap(), "\"abnormal\"");
    }
}
