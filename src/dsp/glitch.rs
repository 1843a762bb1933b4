//! Acquisition glitches: isolated spikes (bit errors, electrical transients), dropouts (runs of one repeated value:
//! a lost connection, a stuck converter) and clipping (flat tops at the input range), found with robust statistics
//! and, for spikes, removed.
//!
//! The scale is robust: the median `m` and sigma = 1.4826 x MAD, the median absolute deviation about `m` (1.4826 makes
//! it the standard deviation of a Gaussian), over the samples outside dropouts. Neither moves when a few samples
//! are 1e20: a spike must not inflate the scale it is measured against, as the mean and the r.m.s. would.
//!
//! - A *spike* is a peak further than [`GlitchParams::spike_sigmas`] from the median AND isolated: within
//!   +-[`GlitchParams::isolation_samples`] of it, at most [`GlitchParams::max_spike_samples`] samples (the peak
//!   among them) reach [`GlitchParams::isolation_ratio`] times its deviation; the run of them around the peak is
//!   the glitch. That is what tells a glitch from a fault impact. An impact rings the structure's resonance f for
//!   many samples, the envelope falling by exp(-zeta 2 pi f / fs) a sample (0.85 at f = fs / 2 and zeta = 0.05,
//!   the worst case below Nyquist), and whatever f, every few samples within 8 of the peak one lands near a crest
//!   again: an impact has four or more samples within a factor 3 of its peak there (measured: the 4th largest is
//!   at 0.41 of the peak or more on every CWRU record). A glitch stands alone. The limit: a resonance above a third
//!   of the rate damped more than zeta = 0.06 rings for 3 samples or fewer, and its impacts would be taken for
//!   spikes. A spike landing on an impact is found as long as it stands that far above the impact's ringing; peaks
//!   are judged largest first and a spike found is left out of the later neighbourhoods, so two glitches close
//!   together do not hide each other.
//! - A *dropout* is a run of one value (zero or any constant) of at least [`GlitchParams::dropout_min_s`] and
//!   [`GlitchParams::dropout_min_samples`]: real vibration on a bearing housing is broadband (rolling noise,
//!   structural resonances in kHz) and crosses a quantisation step many times a millisecond, so a 16-bit record
//!   repeats a value a few samples at most.
//! - *Clipping* is the record's largest or smallest value (after the spikes are removed) held by at least
//!   [`GlitchParams::clip_min_samples`] samples and one in [`GlitchParams::clip_min_per_samples`]: continuous
//!   vibration touches its exact extreme once or twice.
//!
//! Spikes are replaced by the straight line between the good samples either side (the nearest one at an end of
//! the record), so envelopes, kurtosis, crest factor, the speed estimate and severity no longer see them; dropouts
//! and clipped samples are reported, not changed (the caller decides: diagnosis leaves out the windows that
//! overlap a dropout).

use std::ops::Range;

use super::error::DspError;
use super::record::check_finite;
use crate::domain::SampleRate;

/// Sigma of a Gaussian over its median absolute deviation: 1 / Phi^-1(3/4).
pub const MAD_TO_SIGMA: f64 = 1.4826;

/// A glitch setting out of its range ([`GlitchParams::check`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlitchError {
    #[error("glitch setting '{field}' must be {expected}, got {value}")]
    InvalidParam { field: &'static str, expected: &'static str, value: f64 },
}

/// Settings of the glitch detector (checked by [`GlitchParams::check`]). The defaults are explained field by field
/// and measured on the 37 CWRU drive-end records in `docs/results.md` (no spike, no dropout in any of them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlitchParams {
    /// Deviation from the median, in robust sigmas, above which a peak may be a spike (default 8: Gaussian
    /// vibration passes 8 sigma once in 10^15 samples, and an impact that does is kept by the isolation test; at 6
    /// sigma two peaks of the CWRU IR007 record at load 0 pass the isolation test, which no real record may do). A
    /// spike of 10 x r.m.s. (r.m.s. is at least sigma for vibration) on a sample of the opposite sign may fall below.
    pub spike_sigmas: f64,
    /// Most samples within the isolation ratio of a spike's peak around it, the peak included (default 3: a bit
    /// error is one sample, an electrical transient through the converter a few; an impact has more).
    pub max_spike_samples: usize,
    /// Samples either side of a peak searched for neighbours (default 8; see the module docs).
    pub isolation_samples: usize,
    /// A sample within this share of a peak's deviation counts against its isolation (default 0.3: see the module
    /// docs; three of the 16 Gaussian neighbours of a 10-sigma spike reach 3 sigma once in 10^5 spikes).
    pub isolation_ratio: f64,
    /// Shortest dropout in seconds (default 2 ms, many periods of anything above 1 kHz).
    pub dropout_min_s: f64,
    /// Shortest dropout in samples, whatever the rate (default 16).
    pub dropout_min_samples: usize,
    /// Fewest samples at an extreme for clipping (default 4).
    pub clip_min_samples: usize,
    /// And at least one sample in this many (default 10 000).
    pub clip_min_per_samples: usize,
    /// A record whose spikes, dropouts and clipped samples together exceed this share is mostly glitch (default
    /// 0.5: less than half of it is vibration).
    pub max_glitch_share: f64,
}

impl Default for GlitchParams {
    fn default() -> Self {
        Self {
            spike_sigmas: 8.0,
            max_spike_samples: 3,
            isolation_samples: 8,
            isolation_ratio: 0.3,
            dropout_min_s: 0.002,
            dropout_min_samples: 16,
            clip_min_samples: 4,
            clip_min_per_samples: 10_000,
            max_glitch_share: 0.5,
        }
    }
}

/// [`GlitchParams`] that passed [`GlitchParams::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlitchValidParams {
    params: GlitchParams,
}

impl Default for GlitchValidParams {
    fn default() -> Self {
        GlitchParams::default().check().expect("the default glitch settings are valid")
    }
}

impl GlitchValidParams {
    pub fn params(&self) -> &GlitchParams {
        &self.params
    }
}

impl GlitchParams {
    /// The settings, each within its range.
    pub fn check(self) -> Result<GlitchValidParams, GlitchError> {
        let bad = |field, expected, value| Err(GlitchError::InvalidParam { field, expected, value });
        if !(self.spike_sigmas.is_finite() && self.spike_sigmas >= 3.0) {
            return bad("spike_sigmas", "a finite number of at least 3", self.spike_sigmas);
        }
        if !(1..=64).contains(&self.max_spike_samples) {
            return bad("max_spike_samples", "1 to 64", self.max_spike_samples as f64);
        }
        if !(1..=4096).contains(&self.isolation_samples) {
            return bad("isolation_samples", "1 to 4096", self.isolation_samples as f64);
        }
        if !(self.isolation_ratio > 0.0 && self.isolation_ratio < 1.0) {
            return bad("isolation_ratio", "strictly between 0 and 1", self.isolation_ratio);
        }
        if !(self.dropout_min_s.is_finite() && self.dropout_min_s >= 0.0) {
            return bad("dropout_min_s", "a finite number of seconds, at least 0", self.dropout_min_s);
        }
        if self.dropout_min_samples < 2 {
            return bad("dropout_min_samples", "at least 2", self.dropout_min_samples as f64);
        }
        if self.clip_min_samples < 2 {
            return bad("clip_min_samples", "at least 2", self.clip_min_samples as f64);
        }
        if self.clip_min_per_samples < 1 {
            return bad("clip_min_per_samples", "at least 1", self.clip_min_per_samples as f64);
        }
        if !(self.max_glitch_share > 0.0 && self.max_glitch_share <= 1.0) {
            return bad("max_glitch_share", "in (0, 1]", self.max_glitch_share);
        }
        Ok(GlitchValidParams { params: self })
    }
}

/// The robust centre and scale of a record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustScale {
    pub median: f64,
    /// 1.4826 x the median absolute deviation about the median; 0 when more than half the samples are the median.
    pub sigma: f64,
}

/// One run of a repeated value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dropout {
    pub start: usize,
    pub len: usize,
    pub value: f64,
}

impl Dropout {
    pub fn range(&self) -> Range<usize> {
        self.start..self.start + self.len
    }
}

/// One removed spike: its samples and its deviation from the median in robust sigmas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spike {
    pub start: usize,
    pub len: usize,
    pub sigmas: f64,
}

/// Clipped samples at one extreme.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clipped {
    pub value: f64,
    pub samples: usize,
}

/// What [`find_glitches`] found, and the record with its spikes bridged.
#[derive(Debug, Clone, PartialEq)]
pub struct GlitchReport {
    /// Of the samples outside dropouts, as acquired.
    pub scale: RobustScale,
    pub spikes: Vec<Spike>,
    /// Of the peaks beyond `spike_sigmas` kept as vibration, the smallest ratio to the peak of the
    /// (`max_spike_samples` + 1)-th largest deviation within +-`isolation_samples`: how close the record's impacts
    /// came to being taken for spikes (a spike is below `isolation_ratio`). `None` when no peak passed
    /// `spike_sigmas`.
    pub closest_kept: Option<f64>,
    pub dropouts: Vec<Dropout>,
    /// At the largest value, then at the smallest, when each is clipped.
    pub clipped: Vec<Clipped>,
    /// The record with every spike replaced by the line between its good neighbours.
    pub cleaned: Vec<f64>,
    /// The share above which the record is mostly glitch (the settings' `max_glitch_share`).
    pub max_glitch_share: f64,
}

impl GlitchReport {
    pub fn spike_samples(&self) -> usize {
        self.spikes.iter().map(|s| s.len).sum()
    }

    pub fn dropout_samples(&self) -> usize {
        self.dropouts.iter().map(|d| d.len).sum()
    }

    pub fn clipped_samples(&self) -> usize {
        self.clipped.iter().map(|c| c.samples).sum()
    }

    /// Share of the record that is spike, dropout or clipped (a sample counted once: clipped samples in a dropout
    /// run are the dropout's, see [`find_glitches`]).
    pub fn glitch_share(&self) -> f64 {
        let glitched = self.spike_samples() + self.dropout_samples() + self.clipped_samples();
        glitched as f64 / self.cleaned.len().max(1) as f64
    }

    /// More of the record is glitch than the settings allow.
    pub fn is_mostly_glitch(&self) -> bool {
        self.glitch_share() > self.max_glitch_share
    }

    /// The largest spike's deviation in robust sigmas (0 without spikes).
    pub fn largest_spike_sigmas(&self) -> f64 {
        self.spikes.iter().map(|s| s.sigmas).fold(0.0, f64::max)
    }

    /// The record with its spikes bridged, unless it has a dropout: what a recording that is to be learnt from as
    /// healthy may be used as (commissioning, a training set's healthy sources). A run of one value is no healthy
    /// vibration, and the records cut from such a recording are not checked one by one, so it is refused whole.
    pub fn into_cleaned_without_dropouts(self) -> Result<Vec<f64>, DropoutsFound> {
        match self.dropouts.first() {
            Some(&first) => Err(DropoutsFound { count: self.dropouts.len(), first }),
            None => Ok(self.cleaned),
        }
    }
}

/// A recording's dropouts, for a refusal that names them (see [`GlitchReport::into_cleaned_without_dropouts`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropoutsFound {
    pub count: usize,
    pub first: Dropout,
}

impl DropoutsFound {
    /// Where the first dropout starts, s into the recording, at its rate.
    pub fn first_start_s(&self, sample_rate: SampleRate) -> f64 {
        self.first.start as f64 / sample_rate.hz()
    }

    /// How long the first dropout lasts, s, at the recording's rate.
    pub fn first_len_s(&self, sample_rate: SampleRate) -> f64 {
        self.first.len as f64 / sample_rate.hz()
    }

    /// `"N dropout(s) (...), the first L s long at T s into it"`, at the recording's rate.
    pub fn describe(&self, sample_rate: SampleRate) -> String {
        format!(
            "{} dropout{} (runs of one repeated value: a lost connection or a stuck converter), the first {:.4} s long \
             at {:.4} s into it",
            self.count,
            if self.count == 1 { "" } else { "s" },
            self.first_len_s(sample_rate),
            self.first_start_s(sample_rate)
        )
    }
}

/// Median of `values` (reordered); NaN for none.
fn median_in_place(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    let (_, &mut upper, _) = values.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return upper;
    }
    let lower = values[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lower + upper)
}

/// Median and 1.4826 x MAD of the samples `keep` says to use (finite samples).
pub fn robust_scale(samples: &[f64], keep: impl Fn(usize) -> bool) -> RobustScale {
    let mut used: Vec<f64> = samples.iter().enumerate().filter(|&(i, _)| keep(i)).map(|(_, &v)| v).collect();
    let median = median_in_place(&mut used);
    for v in &mut used {
        *v = (*v - median).abs();
    }
    let mad = median_in_place(&mut used);
    RobustScale { median, sigma: MAD_TO_SIGMA * mad }
}

/// Runs of one value of at least `min_len` samples.
fn flat_runs(samples: &[f64], min_len: usize) -> Vec<Dropout> {
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=samples.len() {
        if i == samples.len() || samples[i] != samples[start] {
            if i - start >= min_len {
                runs.push(Dropout { start, len: i - start, value: samples[start] });
            }
            start = i;
        }
    }
    runs
}

/// The fewest samples a dropout holds at `sample_rate`.
#[allow(
    clippy::cast_possible_truncation,
    reason = "seconds (checked finite, non-negative) times a rate of at most 10 MHz, a whole number of samples"
)]
fn dropout_min_len(params: &GlitchParams, sample_rate: SampleRate) -> usize {
    let by_time = (params.dropout_min_s * sample_rate.hz()).ceil() as usize;
    by_time.max(params.dropout_min_samples)
}

/// Find the spikes, dropouts and clipping of `samples` and bridge the spikes. See the module docs. The only
/// error is a record that is empty or not finite.
pub fn find_glitches(
    samples: &[f64],
    sample_rate: SampleRate,
    params: &GlitchValidParams,
) -> Result<GlitchReport, DspError> {
    check_finite(samples)?;
    let p = &params.params;
    let flat = flat_runs(samples, dropout_min_len(p, sample_rate));
    let mut in_flat = vec![false; samples.len()];
    for run in &flat {
        in_flat[run.range()].fill(true);
    }
    let scale = robust_scale(samples, |i| !in_flat[i]);
    let (spikes, closest_kept) =
        if scale.sigma > 0.0 { find_spikes(samples, &in_flat, scale, p) } else { (Vec::new(), None) };
    let mut cleaned = samples.to_vec();
    bridge(&mut cleaned, &spikes);
    let clipped = find_clipping(&cleaned, p);
    // A flat run at a clipped extreme is a flat top of the clipping (or a converter stuck at its rail): counted
    // once, as clipping.
    let clipped_values: Vec<f64> = clipped.iter().map(|c| c.value).collect();
    let dropouts = flat.into_iter().filter(|run| !clipped_values.contains(&run.value)).collect();
    Ok(GlitchReport { scale, spikes, closest_kept, dropouts, clipped, cleaned, max_glitch_share: p.max_glitch_share })
}

/// Peaks far from the median with at most `max_spike_samples` samples within the isolation ratio of them in their
/// neighbourhood; and the smallest isolation ratio among the peaks kept as vibration
/// ([`GlitchReport::closest_kept`]). Peaks are taken largest first; the samples of a spike found are left out of
/// the neighbourhoods of later peaks, so two glitches close together do not hide each other.
fn find_spikes(samples: &[f64], in_flat: &[bool], scale: RobustScale, p: &GlitchParams) -> (Vec<Spike>, Option<f64>) {
    let deviation = |i: usize| (samples[i] - scale.median).abs();
    let threshold = p.spike_sigmas * scale.sigma;
    let n = samples.len();
    let mut peaks: Vec<usize> = (0..n).filter(|&i| !in_flat[i] && deviation(i) > threshold).collect();
    peaks.sort_by(|&a, &b| deviation(b).total_cmp(&deviation(a)).then(a.cmp(&b)));
    let mut removed = vec![false; n];
    let mut spikes = Vec::new();
    let mut closest_kept: Option<f64> = None;
    let mut near = Vec::with_capacity(2 * p.isolation_samples + 1);
    for i in peaks {
        if removed[i] {
            continue;
        }
        let peak = deviation(i);
        let window = i.saturating_sub(p.isolation_samples)..(i + p.isolation_samples + 1).min(n);
        near.clear();
        near.extend(window.clone().filter(|&j| !removed[j]).map(deviation));
        // The peak itself is the largest: the (max_spike_samples + 1)-th largest decides.
        let ratio = if near.len() > p.max_spike_samples {
            let (_, &mut kth, _) = near.select_nth_unstable_by(p.max_spike_samples, |a, b| b.total_cmp(a));
            kth / peak
        } else {
            0.0
        };
        if ratio >= p.isolation_ratio {
            closest_kept = Some(closest_kept.map_or(ratio, |r: f64| r.min(ratio)));
            continue;
        }
        // The glitch: the run of samples within the ratio of the peak around it (other such samples of the window,
        // fewer than `max_spike_samples`, are left: a second glitch is judged as a peak of its own).
        let in_run = |j: usize| !removed[j] && deviation(j) >= p.isolation_ratio * peak;
        let mut start = i;
        while start > window.start && in_run(start - 1) {
            start -= 1;
        }
        let mut end = i + 1;
        while end < window.end && in_run(end) {
            end += 1;
        }
        removed[start..end].fill(true);
        spikes.push(Spike { start, len: end - start, sigmas: peak / scale.sigma });
    }
    spikes.sort_by_key(|s| s.start);
    (spikes, closest_kept)
}

/// Replace every spike's samples by the line between the nearest samples either side that are not spikes (the
/// nearest one's value at an end of the record; 0 when every sample is one, which isolation rules out).
fn bridge(samples: &mut [f64], spikes: &[Spike]) {
    let n = samples.len();
    let mut k = 0;
    while k < spikes.len() {
        // Spikes that touch are bridged as one gap.
        let start = spikes[k].start;
        let mut end = spikes[k].start + spikes[k].len;
        while k + 1 < spikes.len() && spikes[k + 1].start <= end {
            k += 1;
            end = end.max(spikes[k].start + spikes[k].len);
        }
        k += 1;
        let left = start.checked_sub(1).map(|i| (i, samples[i]));
        let right = (end < n).then(|| (end, samples[end]));
        for (i, v) in samples.iter_mut().enumerate().take(end).skip(start) {
            *v = match (left, right) {
                (Some((a, va)), Some((b, vb))) => va + (vb - va) * (i - a) as f64 / (b - a) as f64,
                (Some((_, v)), None) | (None, Some((_, v))) => v,
                (None, None) => 0.0,
            };
        }
    }
}

/// The record's largest and smallest values when each is held by many samples.
fn find_clipping(samples: &[f64], p: &GlitchParams) -> Vec<Clipped> {
    let (lo, hi) = super::record::min_max(samples);
    let peak = lo.abs().max(hi.abs());
    if peak == 0.0 {
        return Vec::new();
    }
    let min_count = (samples.len() / p.clip_min_per_samples).max(p.clip_min_samples);
    let tolerance = peak * 1e-9;
    let mut clipped = Vec::new();
    for value in [hi, lo] {
        let count = samples.iter().filter(|&&v| (v - value).abs() <= tolerance).count();
        if count >= min_count && !clipped.iter().any(|c: &Clipped| c.value == value) {
            clipped.push(Clipped { value, samples: count });
        }
    }
    clipped
}

#[cfg(test)]
mod tests;
