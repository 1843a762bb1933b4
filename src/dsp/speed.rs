//! Shaft speed from the vibration itself: a harmonic comb in the record's spectrum, searched within a prior speed
//! range, refined below one bin, with a confidence figure; and the same estimate over sub-windows, to see whether the
//! speed drifts within a record.
//!
//! What the spectrum holds, and what the estimator does about it:
//! - the shaft's harmonics `h f0` (unbalance, misalignment, looseness), often up to 20-40x, none of which need be the
//!   strongest line;
//! - lines of other origin: the electric supply (50/60 Hz and harmonics; a 4-pole motor near synchronous speed puts
//!   its 2x within a fraction of a hertz of the supply line), bearing lines (BPFO, BPFI and their sidebands, which are
//!   not integer orders), resonances; in a line-dense spectrum some of them line up almost like a comb over a few
//!   harmonics.
//!
//! Steps:
//! 1. **Spectrum.** Power of the real FFT (the crate's [`FftPlanCache`]) of the mean-removed record under a periodic
//!    Hann window (both applied to the transform, exactly), bins `fs / n` apart, up to `refine_harmonics` times the
//!    prior's high end (or 95 % of Nyquist). Each bin is divided by a background: the median of its block of
//!    `background_hz`, interpolated between block centres. The comb reads the magnitude's
//!    `ln(magnitude / background)` (half the power's), clipped to `[0, ln harmonic_cap_ratio]`, so a
//!    harmonic counts at most as much as a line `harmonic_cap_ratio` times its background, however strong: one
//!    resonance or bearing line cannot carry a candidate. Bins within two bins (plus 0.2 % for supply drift) of a
//!    multiple of a `mains_hz` frequency are masked: a harmonic falling there is left out of its candidate's comb
//!    instead of counting as absent (or as present).
//! 2. **Search.** Comb score `C(f) = sum_h min(L(h f), cap) / h / sum_h 1 / h` over the unmasked harmonics
//!    `h <= search_harmonics` (at least [`MIN_COMB_HARMONICS`] of them), `L` interpolated between bins, on a grid over
//!    the prior with a step of the comb's resolution `fs / (n H)`. The `1 / h` weights put the low
//!    harmonics, the strongest and least confusable, first, and make a candidate at twice the speed lose the odd
//!    harmonics it cannot explain. The [`SEARCH_CANDIDATES`] best local maxima are kept, and to them are added the
//!    speeds the strongest peaks in the prior's 1x, 2x and 3x ranges imply ([`PEAK_HYPOTHESES`] per range): at 1 s a
//!    comb over mid harmonics can favour a near-comb of bearing lines, while the shaft's low harmonics sit exactly
//!    where a line of the spectrum is.
//! 3. **Refinement.** For each candidate `f`, the peak of each harmonic `h <= refine_harmonics` is looked for within
//!    `h u + 0.3` bins of `h f` (`u` the comb's resolution): it must be a local maximum at least `detect_ratio` times
//!    its background. Its position comes from the exact relation of a periodic Hann window's bins around a tone
//!    (Grandke 1983: the ratio `a` of the larger neighbour to the peak gives an offset `(2a - 1) / (1 + a)` bins).
//!    Each harmonic's `f_h / h` is a speed; their median, weighted by `h` and the harmonic's clipped strength `s_h`,
//!    picks the inliers (peaks within a quarter bin of `h` times it), and the speed is the weighted least-squares fit
//!    `sum s_h h f_h / sum s_h h^2` over them, inliers chosen again once around the fit. The fit is then done again
//!    around its own speed with gates that widen by its standard error instead of the comb's resolution (reaching
//!    high harmonics the first speed was too coarse to gate), and the better of the two is kept. The candidate's score, its
//!    **harmonic fraction**, is `sum_inliers s_h / h` over `cap sum_h 1 / h` (all its unmasked harmonics): 1 when
//!    every harmonic is a line at least `harmonic_cap_ratio` times its background, 0 when none is found.
//! 4. **Octave guard.** A comb at twice the true speed explains every even harmonic and, when the fundamental is
//!    missing, can score higher than the true one. So the best candidate `F` gives way to `F / 2` (then `F / 3`) when
//!    that lies in the prior and the harmonics of `F / k` that `F` does not share stand, on average, at least half as
//!    high above their background (in `ln`) as the ones it does ([`OCTAVE_EVIDENCE_RATIO`]), up to the highest line
//!    `F` fits.
//! 5. **Confidence.** `1 - r / s1`, with `s1` the winner's harmonic fraction and `r` the best rival's, less the lines
//!    the winner fits as other harmonics. A rival is any other refined candidate that is a different speed: more than
//!    the comb's resolution away, and not within a quarter bin of 2, 3, 1/2 or 1/3 of the winner (the octave guard
//!    has ruled on those). A line both fit under different harmonic numbers is the winner's: a comb that re-explains
//!    the winner's lines (3/2 of a speed whose fundamental is missing) is no rival, while a near-comb of bearing lines
//!    that claims the winner's 1x as its own 1x competes for it. An estimate is **confident** when its confidence is
//!    at least `min_confidence` (0.2) and its harmonic fraction at least `min_harmonic_fraction` (0.2).
//!
//! A shaft turning within about two bins of a supply frequency (a 2-pole motor at no load, 1x near 50 or 60 Hz) has
//! most of its harmonics masked; its estimate then comes out not confident rather than wrong. Give `mains_hz` only the
//! grid's frequency (or none) for such machines.
//!
//! [`estimate_speed_drift`] runs the estimate on consecutive windows; its drift figure is the second largest
//! departure of a confident window from their median (so one window's wrong estimate does not make a drift), and
//! [`SpeedDrift::varies`] compares it with a tolerance: the caller's, e.g. the slip tolerance of a model's lines.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::error::DspError;
use super::plan::FftPlanCache;
use super::record::{check_record, power_of_two_scale};
use crate::domain::{DomainError, SampleRate, ShaftSpeed};

/// A whole, non-negative figure (a bin or sample position, a harmonic number, a count) as a `usize`. The cast
/// saturates (negative and NaN to 0, too large to `usize::MAX`), and every index is clamped to its buffer by its
/// caller, so no value can index out of range.
#[allow(clippy::cast_possible_truncation, reason = "a saturating cast; callers clamp indices to their buffer")]
fn to_index(position: f64) -> usize {
    position as usize
}

/// Fewest unmasked harmonics a candidate's comb may have, and the fewest harmonics of the prior's high end that must
/// lie below Nyquist.
pub const MIN_COMB_HARMONICS: usize = 5;
/// Fewest shaft revolutions, at the prior's low end, a record must hold: below that the 1x line is within a few bins
/// of 0 Hz and the comb cannot resolve the prior.
pub const MIN_REVOLUTIONS: f64 = 8.0;
/// Local maxima of the search comb that go on to refinement.
pub const SEARCH_CANDIDATES: usize = 5;
/// Strongest peaks per harmonic range (1x, 2x, 3x of the prior) whose implied speeds also go to refinement.
pub const PEAK_HYPOTHESES: usize = 3;
/// How high, on average and relative to the shared ones, a subharmonic's own harmonics must stand for the octave guard
/// to take it.
pub const OCTAVE_EVIDENCE_RATIO: f64 = 0.5;
/// Highest level (in caps, so 1000x the background with the default cap of 10x) a harmonic counts with in the octave
/// guard.
pub const OCTAVE_LEVEL_CAP: f64 = 3.0;
/// Most grid points of the search comb; a wide prior on a long record gets a coarser step instead of more time.
pub const MAX_SEARCH_POINTS: usize = 200_000;
/// Supply frequencies accepted (rail 16.7 Hz to aircraft 400 Hz, with room), and how many.
const MAINS_RANGE_HZ: std::ops::RangeInclusive<f64> = 10.0..=1000.0;
const MAX_MAINS: usize = 8;
/// Half-width of the mask around each supply harmonic, in bins, plus [`MAINS_DRIFT`] of the harmonic's frequency.
const MAINS_GUARD_BINS: f64 = 2.0;
/// How far a supply frequency may wander, as a fraction: grids hold 50/60 Hz within about 0.2 %.
const MAINS_DRIFT: f64 = 0.002;
/// Gate of the refinement beyond the comb's resolution, and the inlier tolerance, in bins.
const GATE_BINS: f64 = 0.3;
const INLIER_BINS: f64 = 0.25;
/// Fewest bins per background block.
const MIN_BACKGROUND_BINS: usize = 8;

/// Errors of the speed estimate: what is wrong with the record, the speed range or the settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpeedError {
    #[error("{source}")]
    Signal { source: DspError },
    #[error("speed range {low_rpm} to {high_rpm} rpm: {source}")]
    PriorSpeed { low_rpm: f64, high_rpm: f64, source: DomainError },
    #[error("speed range {low_rpm} to {high_rpm} rpm: the low end must be below the high end")]
    PriorInverted { low_rpm: f64, high_rpm: f64 },
    #[error("speed range around {nominal_rpm} rpm: the fraction must be above 0 and below 1, got {fraction}")]
    PriorFraction { nominal_rpm: f64, fraction: f64 },
    #[error("speed estimator setting '{field}' must be {expected}, got {value}")]
    InvalidParam { field: &'static str, expected: &'static str, value: f64 },
    #[error(
        "the record lasts {duration_s:.4} s; a speed estimate down to {low_rpm} rpm needs at least {needed_s:.4} s \
         ({MIN_REVOLUTIONS} revolutions at the low end of the speed range)"
    )]
    TooShort { duration_s: f64, low_rpm: f64, needed_s: f64 },
    #[error(
        "sample rate {sample_rate_hz} Hz is too low for a speed range up to {high_rpm} rpm: the first \
         {MIN_COMB_HARMONICS} harmonics reach {needed_hz:.1} Hz, which needs a sample rate above {min_rate_hz:.1} Hz"
    )]
    SampleRateTooLow { sample_rate_hz: f64, high_rpm: f64, needed_hz: f64, min_rate_hz: f64 },
    #[error("speed drift window must be a positive, finite number of seconds, got {window_s}")]
    DriftWindow { window_s: f64 },
    #[error("the spectrum has {bins} bins; a record of {samples} samples has {} one-sided bins", samples / 2 + 1)]
    SpectrumLength { bins: usize, samples: usize },
    #[error("bin {bin} of the spectrum is not a finite number")]
    NonFiniteSpectrum { bin: usize },
}

impl From<DspError> for SpeedError {
    fn from(source: DspError) -> Self {
        SpeedError::Signal { source }
    }
}

/// The speed range the shaft is known to run in: the machine's, a model's training range widened, or a request's.
/// Serialised as `[low_rpm, high_rpm]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "[f64; 2]", into = "[f64; 2]")]
pub struct SpeedPrior {
    low: ShaftSpeed,
    high: ShaftSpeed,
    /// The ends as given, so a range reads back as written (rpm -> Hz -> rpm need not round-trip).
    low_rpm: f64,
    high_rpm: f64,
}

impl SpeedPrior {
    pub fn new(low: ShaftSpeed, high: ShaftSpeed) -> Result<Self, SpeedError> {
        Self::with_rpm(low, high, low.rpm(), high.rpm())
    }

    fn with_rpm(low: ShaftSpeed, high: ShaftSpeed, low_rpm: f64, high_rpm: f64) -> Result<Self, SpeedError> {
        if low.hz() >= high.hz() {
            return Err(SpeedError::PriorInverted { low_rpm, high_rpm });
        }
        Ok(Self { low, high, low_rpm, high_rpm })
    }

    pub fn from_rpm(low_rpm: f64, high_rpm: f64) -> Result<Self, SpeedError> {
        let speed =
            |rpm| ShaftSpeed::from_rpm(rpm).map_err(|source| SpeedError::PriorSpeed { low_rpm, high_rpm, source });
        Self::with_rpm(speed(low_rpm)?, speed(high_rpm)?, low_rpm, high_rpm)
    }

    /// `nominal (1 - fraction)` to `nominal (1 + fraction)`, e.g. a nameplate speed +-15 %.
    pub fn around(nominal: ShaftSpeed, fraction: f64) -> Result<Self, SpeedError> {
        if !(fraction.is_finite() && fraction > 0.0 && fraction < 1.0) {
            return Err(SpeedError::PriorFraction { nominal_rpm: nominal.rpm(), fraction });
        }
        Self::from_rpm(nominal.rpm() * (1.0 - fraction), nominal.rpm() * (1.0 + fraction))
    }

    /// This range with its low end lowered and its high end raised by `fraction` of themselves, e.g. a model's
    /// training range widened by 10 %.
    pub fn widened(self, fraction: f64) -> Result<Self, SpeedError> {
        if !(fraction.is_finite() && (0.0..1.0).contains(&fraction)) {
            return Err(SpeedError::PriorFraction { nominal_rpm: self.low_rpm, fraction });
        }
        Self::from_rpm(self.low_rpm * (1.0 - fraction), self.high_rpm * (1.0 + fraction))
    }

    pub fn low(&self) -> ShaftSpeed {
        self.low
    }

    pub fn high(&self) -> ShaftSpeed {
        self.high
    }

    fn contains_hz(&self, hz: f64) -> bool {
        hz >= self.low.hz() && hz <= self.high.hz()
    }
}

impl TryFrom<[f64; 2]> for SpeedPrior {
    type Error = SpeedError;
    fn try_from([low_rpm, high_rpm]: [f64; 2]) -> Result<Self, Self::Error> {
        Self::from_rpm(low_rpm, high_rpm)
    }
}

impl From<SpeedPrior> for [f64; 2] {
    fn from(prior: SpeedPrior) -> [f64; 2] {
        [prior.low_rpm, prior.high_rpm]
    }
}

/// Unchecked settings of the speed estimator; see the module docs for what each does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeedEstimatorParams {
    /// Harmonics of the search comb.
    pub search_harmonics: usize,
    /// Harmonics the refinement looks for (as many as lie below 95 % of Nyquist).
    pub refine_harmonics: usize,
    /// Peak-to-background ratio at which a harmonic counts fully; stronger lines count no more.
    pub harmonic_cap_ratio: f64,
    /// Peak-to-background ratio a harmonic's peak needs to be used by the refinement.
    pub detect_ratio: f64,
    /// Width of the blocks whose median is the background.
    pub background_hz: f64,
    /// Supply frequencies whose harmonics are masked (empty: none).
    pub mains_hz: Vec<f64>,
    /// Confidence (margin over the best rival, module docs step 5) at and above which an estimate is confident.
    pub min_confidence: f64,
    /// Harmonic fraction an estimate needs, besides its confidence, to be confident.
    pub min_harmonic_fraction: f64,
}

impl Default for SpeedEstimatorParams {
    /// 10 search and 40 refinement harmonics (a 30 Hz shaft's 40th harmonic is at 1.2 kHz, below Nyquist at any
    /// accelerometer rate; on the CWRU records 20 search harmonics were no more accurate and took 2x the search
    /// time); lines count up to 10x their background and from 2x it; 20 Hz background blocks (wider
    /// than a line, narrower than the spectrum's slopes); both supply frequencies masked, since a record does not say
    /// which grid its motor ran on.
    fn default() -> Self {
        Self {
            search_harmonics: 10,
            refine_harmonics: 40,
            harmonic_cap_ratio: 10.0,
            detect_ratio: 2.0,
            background_hz: 20.0,
            mains_hz: vec![50.0, 60.0],
            min_confidence: 0.2,
            min_harmonic_fraction: 0.2,
        }
    }
}

impl SpeedEstimatorParams {
    pub fn search_harmonics(mut self, harmonics: usize) -> Self {
        self.search_harmonics = harmonics;
        self
    }

    pub fn refine_harmonics(mut self, harmonics: usize) -> Self {
        self.refine_harmonics = harmonics;
        self
    }

    pub fn harmonic_cap_ratio(mut self, ratio: f64) -> Self {
        self.harmonic_cap_ratio = ratio;
        self
    }

    pub fn detect_ratio(mut self, ratio: f64) -> Self {
        self.detect_ratio = ratio;
        self
    }

    pub fn background_hz(mut self, hz: f64) -> Self {
        self.background_hz = hz;
        self
    }

    pub fn mains_hz(mut self, mains_hz: Vec<f64>) -> Self {
        self.mains_hz = mains_hz;
        self
    }

    pub fn min_confidence(mut self, confidence: f64) -> Self {
        self.min_confidence = confidence;
        self
    }

    pub fn min_harmonic_fraction(mut self, fraction: f64) -> Self {
        self.min_harmonic_fraction = fraction;
        self
    }

    pub fn check(self) -> Result<SpeedEstimatorValidParams, SpeedError> {
        let invalid = |field, expected, value: f64| Err(SpeedError::InvalidParam { field, expected, value });
        let harmonics_ok = |h: usize| (MIN_COMB_HARMONICS..=400).contains(&h);
        if !harmonics_ok(self.search_harmonics) {
            return invalid("search_harmonics", "between 5 and 400", self.search_harmonics as f64);
        }
        if !harmonics_ok(self.refine_harmonics) {
            return invalid("refine_harmonics", "between 5 and 400", self.refine_harmonics as f64);
        }
        if !(self.detect_ratio.is_finite() && self.detect_ratio > 1.0) {
            return invalid("detect_ratio", "a finite number above 1", self.detect_ratio);
        }
        if !(self.harmonic_cap_ratio.is_finite() && self.harmonic_cap_ratio > self.detect_ratio) {
            return invalid("harmonic_cap_ratio", "a finite number above detect_ratio", self.harmonic_cap_ratio);
        }
        if !(self.background_hz.is_finite() && self.background_hz > 0.0) {
            return invalid("background_hz", "a finite number of hertz above 0", self.background_hz);
        }
        if self.mains_hz.len() > MAX_MAINS {
            return invalid("mains_hz", "at most 8 supply frequencies", self.mains_hz.len() as f64);
        }
        if let Some(&bad) = self.mains_hz.iter().find(|f| !(MAINS_RANGE_HZ.contains(*f))) {
            return invalid("mains_hz", "supply frequencies between 10 Hz and 1000 Hz", bad);
        }
        for (field, value) in
            [("min_confidence", self.min_confidence), ("min_harmonic_fraction", self.min_harmonic_fraction)]
        {
            if !(0.0..=1.0).contains(&value) {
                return invalid(field, "between 0 and 1", value);
            }
        }
        Ok(SpeedEstimatorValidParams {
            cap_ln: self.harmonic_cap_ratio.ln(),
            detect_ln: self.detect_ratio.ln(),
            inverse_harmonics: (1..=self.search_harmonics).map(|h| 1.0 / h as f64).collect(),
            params: self,
        })
    }
}

/// Checked settings; estimate with [`SpeedEstimatorValidParams::estimate`] or [`estimate_shaft_speed`].
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedEstimatorValidParams {
    params: SpeedEstimatorParams,
    cap_ln: f64,
    detect_ln: f64,
    /// `1 / h` for the search comb's harmonics.
    inverse_harmonics: Vec<f64>,
}

impl Default for SpeedEstimatorValidParams {
    fn default() -> Self {
        SpeedEstimatorParams::default().check().expect("the default speed estimator settings are valid")
    }
}

impl SpeedEstimatorValidParams {
    pub fn params(&self) -> &SpeedEstimatorParams {
        &self.params
    }

    /// The shaft speed of `samples`; see [`estimate_shaft_speed`].
    pub fn estimate(
        &self,
        samples: &[f64],
        sample_rate: SampleRate,
        prior: SpeedPrior,
    ) -> Result<SpeedEstimate, SpeedError> {
        estimate_shaft_speed(samples, sample_rate, prior, self)
    }
}

/// A shaft speed read from a record's spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedEstimate {
    /// The estimate, within the prior.
    #[serde(rename = "rpm")]
    pub speed: ShaftSpeed,
    /// `1 - r / s1`: the margin of this speed's harmonic fraction over the best rival's (module docs, step 5), in
    /// `[0, 1]`.
    pub confidence: f64,
    /// Confidence and harmonic fraction at or above their thresholds.
    pub confident: bool,
    /// The share of the comb this speed explains (see the module docs), in `[0, 1]`.
    pub harmonic_fraction: f64,
    /// Harmonics whose peaks the refined speed fits.
    pub harmonics_used: usize,
    /// Standard error of the fit from its residuals (`None` with fewer than 2 harmonics).
    pub uncertainty_rpm: Option<f64>,
    /// The rival the confidence is measured against.
    pub runner_up_rpm: Option<f64>,
    /// The range searched.
    #[serde(rename = "range_rpm")]
    pub prior: SpeedPrior,
}

/// The shaft speed of `samples` (any finite record of at least [`MIN_REVOLUTIONS`] revolutions at the prior's low end)
/// within `prior`. See the module docs. Pure and synchronous; an estimate that is not confident is still an estimate
/// (`confident` says so), errors are for records and ranges that cannot be searched at all.
pub fn estimate_shaft_speed(
    samples: &[f64],
    sample_rate: SampleRate,
    prior: SpeedPrior,
    params: &SpeedEstimatorValidParams,
) -> Result<SpeedEstimate, SpeedError> {
    check_searchable(samples.len(), sample_rate, prior)?;
    with_record_rfft(samples, |rfft| estimate_shaft_speed_from_rfft(rfft, samples.len(), sample_rate, prior, params))
}

/// [`estimate_shaft_speed`] from the record's one-sided DFT (`n / 2 + 1` bins of the real forward transform of its
/// `n` samples, at any scale, with or without its mean): the transform an envelope spectrum starts with, so a caller
/// that has it pays only for the search.
pub fn estimate_shaft_speed_from_rfft(
    rfft: &[Complex64],
    samples: usize,
    sample_rate: SampleRate,
    prior: SpeedPrior,
    params: &SpeedEstimatorValidParams,
) -> Result<SpeedEstimate, SpeedError> {
    check_searchable(samples, sample_rate, prior)?;
    if rfft.len() != samples / 2 + 1 {
        return Err(SpeedError::SpectrumLength { bins: rfft.len(), samples });
    }
    let f_max = (params.params.refine_harmonics as f64 * prior.high.hz()).min(0.95 * sample_rate.nyquist_hz());
    let spectrum = WhitenedSpectrum::new(rfft, samples, sample_rate, f_max, params)?;
    let search = Search { spectrum: &spectrum, prior, params };
    let mut candidates: Vec<Candidate> = search.starting_points().into_iter().map(|f| search.refine(f)).collect();
    let best = candidates.iter().max_by(|a, b| a.score.total_cmp(&b.score)).expect("at least one candidate").clone();
    let (best, guard) = search.octave_guard(best);
    candidates.extend(guard);
    let runner_up = candidates
        .iter()
        .filter(|c| search.is_different_speed(c.hz, best.hz))
        .map(|c| (c, search.rival_score(c, &best)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let confidence = match runner_up {
        _ if best.score <= 0.0 => 0.0,
        Some((_, rival)) => (1.0 - rival / best.score).max(0.0),
        None => 1.0,
    };
    let p = &params.params;
    let speed = ShaftSpeed::from_hz(best.hz.clamp(prior.low.hz(), prior.high.hz())).expect("within the prior");
    Ok(SpeedEstimate {
        speed,
        confidence,
        confident: confidence >= p.min_confidence && best.score >= p.min_harmonic_fraction && best.score > 0.0,
        harmonic_fraction: best.score,
        harmonics_used: best.lines.len(),
        uncertainty_rpm: best.uncertainty_hz.map(|u| u * 60.0),
        runner_up_rpm: runner_up.map(|(r, _)| r.hz * 60.0),
        prior,
    })
}

/// The record is long enough to resolve the prior and sampled fast enough for its harmonics.
fn check_searchable(samples: usize, sample_rate: SampleRate, prior: SpeedPrior) -> Result<(), SpeedError> {
    let duration_s = samples as f64 / sample_rate.hz();
    let needed_s = MIN_REVOLUTIONS / prior.low.hz();
    if duration_s < needed_s {
        return Err(SpeedError::TooShort { duration_s, low_rpm: prior.low.rpm(), needed_s });
    }
    let needed_hz = MIN_COMB_HARMONICS as f64 * prior.high.hz();
    if needed_hz >= 0.95 * sample_rate.nyquist_hz() {
        return Err(SpeedError::SampleRateTooLow {
            sample_rate_hz: sample_rate.hz(),
            high_rpm: prior.high.rpm(),
            needed_hz,
            min_rate_hz: needed_hz / 0.95 * 2.0,
        });
    }
    Ok(())
}

/// `ln(magnitude / background)` of a record's Hann-windowed spectrum, where above 0, up to the highest harmonic looked
/// at, and the bins masked around supply harmonics.
#[derive(Debug, Clone)]
struct WhitenedSpectrum {
    bin_hz: f64,
    /// Squared magnitude of each bin (ratios only matter, so no square roots but at peaks).
    power: Vec<f64>,
    /// `ln(magnitude / background)` where the magnitude is above its background, 0 elsewhere.
    excess_ln: Vec<f64>,
    /// The comb's reading: `excess_ln` clipped to the cap.
    clipped: Vec<f64>,
    masked: Vec<bool>,
    /// 0 where `masked`, 1 elsewhere: the comb multiplies instead of branching.
    unmasked: Vec<f64>,
    cap_ln: f64,
}

impl WhitenedSpectrum {
    fn new(
        rfft: &[Complex64],
        n: usize,
        sample_rate: SampleRate,
        f_max: f64,
        params: &SpeedEstimatorValidParams,
    ) -> Result<Self, SpeedError> {
        let bin_hz = sample_rate.hz() / n as f64;
        // Two bins beyond f_max so a harmonic at f_max has neighbours to interpolate with.
        let last = (to_index((f_max / bin_hz).ceil()) + 2).min(n / 2);
        // Only the bins read (and the one past them the window reaches) need be finite.
        let read = &rfft[..rfft.len().min(last + 2)];
        if let Some(bin) = read.iter().position(|b| !(b.re.is_finite() && b.im.is_finite())) {
            return Err(SpeedError::NonFiniteSpectrum { bin });
        }
        let power = hann_powers(rfft, n, last);
        let background = block_median_background(&power, params.params.background_hz / bin_hz);
        // Only lines above their background matter (every threshold is above 1x), so the logarithm is taken only
        // there: about half the bins.
        let excess_ln: Vec<f64> = power
            .iter()
            .zip(&background)
            .map(|(&p, &b)| {
                if p <= b {
                    0.0
                } else if b > 0.0 {
                    // ln of the magnitude ratio, half that of the power ratio.
                    0.5 * (p / b).ln()
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        let clipped = excess_ln.iter().map(|&l| l.min(params.cap_ln)).collect();
        let masked = mains_mask(excess_ln.len(), bin_hz, &params.params.mains_hz);
        let unmasked = masked.iter().map(|&m| if m { 0.0 } else { 1.0 }).collect();
        Ok(Self { bin_hz, power, excess_ln, clipped, masked, unmasked, cap_ln: params.cap_ln })
    }

    fn len(&self) -> usize {
        self.power.len()
    }

    /// The Hann offset of a tone whose peak is bin `k` (see [`hann_peak_offset`]).
    fn peak_offset(&self, k: usize) -> f64 {
        hann_peak_offset(self.power[k - 1].sqrt(), self.power[k].sqrt(), self.power[k + 1].sqrt())
    }

    /// Whether the bin nearest `hz` is masked; `None` past the spectrum's last interpolable bin.
    fn masked_at(&self, hz: f64) -> Option<bool> {
        let position = hz / self.bin_hz;
        (position < (self.len() - 1) as f64).then(|| self.masked[to_index(position.round())])
    }

    /// The strongest local maximum within `gate_hz` of `hz`, if it is unmasked, at least `detect_ln` above its
    /// background and not on the gate's edge; its frequency is refined by the Hann relation (module docs).
    fn peak_near(&self, hz: f64, gate_hz: f64, detect_ln: f64) -> Option<HarmonicPeak> {
        let lo = to_index(((hz - gate_hz) / self.bin_hz).floor().max(1.0));
        let hi = to_index(((hz + gate_hz) / self.bin_hz).ceil()).min(self.len() - 2);
        let k = (lo..=hi).max_by(|&a, &b| self.power[a].total_cmp(&self.power[b]))?;
        let (left, centre, right) = (self.power[k - 1], self.power[k], self.power[k + 1]);
        if self.masked[k] || self.excess_ln[k] < detect_ln || left > centre || right > centre {
            return None;
        }
        Some(HarmonicPeak {
            hz: (k as f64 + self.peak_offset(k)) * self.bin_hz,
            strength: self.excess_ln[k].min(self.cap_ln),
            level: self.excess_ln[k],
        })
    }
}

/// A harmonic's peak: refined frequency, `ln(peak / background)` clipped to the cap (`strength`) and unclipped.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HarmonicPeak {
    hz: f64,
    strength: f64,
    level: f64,
}

/// Longest record whose transform buffers the per-thread workspace of [`estimate_shaft_speed`] keeps between calls
/// (40 bytes a sample, so 40 MiB); longer records get buffers of their own that are freed on return.
pub const SPEED_WORKSPACE_MAX_SAMPLES: usize = 1 << 20;

/// The transform's input copy, output and scratch, kept per thread: allocating and zeroing them on every call cost
/// about as much as the transform itself (the allocator hands the pages back to the system between calls and takes
/// a page fault on each when they come back), and the drift check calls the estimate once per window.
#[derive(Default)]
struct RfftBuffers {
    input: Vec<f64>,
    spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

thread_local! {
    static RFFT_BUFFERS: std::cell::RefCell<RfftBuffers> = std::cell::RefCell::new(RfftBuffers::default());
}

/// Runs `f` on the one-sided DFT of `samples` (see [`record_rfft`]), in this thread's buffers when the record is at
/// most [`SPEED_WORKSPACE_MAX_SAMPLES`] long and no other call holds them, else in buffers of its own.
fn with_record_rfft<T>(
    samples: &[f64],
    f: impl FnOnce(&[Complex64]) -> Result<T, SpeedError>,
) -> Result<T, SpeedError> {
    if samples.len() > SPEED_WORKSPACE_MAX_SAMPLES {
        let mut buffers = RfftBuffers::default();
        return f(record_rfft(samples, &mut buffers)?);
    }
    RFFT_BUFFERS.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buffers) => f(record_rfft(samples, &mut buffers)?),
        Err(_) => f(record_rfft(samples, &mut RfftBuffers::default())?),
    })
}

/// The one-sided DFT of `samples` (checked: finite, long enough, not constant), divided by a power of two near their
/// largest magnitude (only exponents change; the sums stay far from overflow for any finite record), in `buffers`.
fn record_rfft<'b>(samples: &[f64], buffers: &'b mut RfftBuffers) -> Result<&'b [Complex64], SpeedError> {
    let scan = check_record(samples)?;
    let inverse_scale = 1.0 / power_of_two_scale(scan.max_abs);
    let plan = FftPlanCache::global().real_forward(samples.len());
    let RfftBuffers { input, spectrum, scratch } = buffers;
    input.clear();
    input.extend(samples.iter().map(|x| x * inverse_scale));
    // The transform writes every output bin and needs no particular contents in its scratch.
    spectrum.resize(samples.len() / 2 + 1, Complex64::new(0.0, 0.0));
    scratch.resize(plan.get_scratch_len(), Complex64::new(0.0, 0.0));
    plan.process_with_scratch(input, spectrum, scratch).map_err(|err| DspError::Fft { detail: err.to_string() })?;
    Ok(spectrum)
}

/// Squared magnitudes of bins `0..=last` (`last <= n / 2`) of the DFT of a record of `n` samples minus their mean,
/// under a periodic Hann window, from its one-sided DFT `rfft` (divided by a power of two, see below).
///
/// Both are applied to the spectrum rather than the record, exactly: removing the mean zeroes bin 0, and the periodic
/// Hann window `(1 - cos(2 pi t / n)) / 2` turns bin `k` into `X[k] / 2 - (X[k - 1] + X[k + 1]) / 4`, with
/// `X[-j] = conj(X[j])` and `X[n - j] = conj(X[j])` beyond the one-sided bins. That spares a cosine per sample.
fn hann_powers(rfft: &[Complex64], n: usize, last: usize) -> Vec<f64> {
    // Squares stay finite whatever the caller's scale: bins are divided by a power of two near the largest (only
    // ratios of powers are used, so the result stays divided).
    // (A comparison rather than `f64::max`, whose NaN rules keep the loop from vectorising; the bins are finite.)
    let used = &rfft[1..rfft.len().min(last + 2)];
    let largest = used.iter().fold(0.0_f64, |m, b| {
        let a = b.re.abs().max(b.im.abs());
        if a > m {
            a
        } else {
            m
        }
    });
    let inverse_scale = 1.0 / power_of_two_scale(largest);
    let power = |below: Complex64, centre: Complex64, above: Complex64| {
        let windowed = (centre * 0.5 - (below + above) * 0.25) * inverse_scale;
        windowed.re * windowed.re + windowed.im * windowed.im
    };
    let zero = Complex64::new(0.0, 0.0);
    // Bin k's neighbours as the DFT has them: bin 0 is zeroed (the mean), bin -1 is conj(bin 1), bins past n / 2 are
    // conj(bin n - j).
    let bin = |j: usize| match j {
        0 => zero,
        j if j < rfft.len() => rfft[j],
        j => rfft[n - j].conj(),
    };
    let mut out = Vec::with_capacity(last + 1);
    out.push(power(bin(1).conj(), zero, bin(1)));
    let interior_end = last.min(rfft.len() - 2);
    if interior_end >= 1 {
        out.push(power(zero, rfft[1], rfft[2]));
        out.extend(rfft[1..=interior_end + 1].windows(3).map(|w| power(w[0], w[1], w[2])));
    }
    out.extend((out.len()..=last).map(|k| power(bin(k - 1), bin(k), bin(k + 1))));
    out
}

/// Per bin, the median of its block of `block_bins` bins (at least [`MIN_BACKGROUND_BINS`]), linear between block
/// centres and flat beyond the first and last centre. The powers are finite and not negative (squares), so their
/// bit patterns, read as integers, sort as the values do: the selection compares integers instead of calling
/// `f64::total_cmp`, and picks the same value.
fn block_median_background(power: &[f64], block_bins: f64) -> Vec<f64> {
    let block = to_index(block_bins.round()).max(MIN_BACKGROUND_BINS).min(power.len());
    let mut scratch: Vec<u64> = Vec::with_capacity(block);
    let (centres, medians): (Vec<f64>, Vec<f64>) = power
        .chunks(block)
        .enumerate()
        .map(|(i, chunk)| {
            scratch.clear();
            // `+ 0.0` turns a -0.0 (none arises from a sum of squares) into 0.0, whose bits sort first.
            scratch.extend(chunk.iter().map(|p| (p + 0.0).to_bits()));
            let middle = scratch.len() / 2;
            let (_, median, _) = scratch.select_nth_unstable(middle);
            ((i * block) as f64 + (chunk.len() - 1) as f64 / 2.0, f64::from_bits(*median))
        })
        .unzip();
    // Flat before the first centre and after the last, a straight line between neighbouring centres.
    let mut background = Vec::with_capacity(power.len());
    let first_interior = to_index(centres[0].ceil());
    background.resize(first_interior.min(power.len()), medians[0]);
    for (c, m) in centres.windows(2).zip(medians.windows(2)) {
        let end = to_index(c[1].ceil()).min(power.len());
        let slope = (m[1] - m[0]) / (c[1] - c[0]);
        background.extend((background.len()..end).map(|k| m[0] + (k as f64 - c[0]) * slope));
    }
    let last_median = medians[medians.len() - 1];
    background.resize(power.len(), last_median);
    background
}

/// Bins within [`MAINS_GUARD_BINS`] (plus [`MAINS_DRIFT`]) of a multiple of a supply frequency.
fn mains_mask(len: usize, bin_hz: f64, mains_hz: &[f64]) -> Vec<bool> {
    let mut masked = vec![false; len];
    let top_hz = len as f64 * bin_hz;
    for &mains in mains_hz {
        let mut line_hz = mains;
        while line_hz - MAINS_GUARD_BINS * bin_hz < top_hz {
            let half_width = MAINS_GUARD_BINS * bin_hz + MAINS_DRIFT * line_hz;
            let lo = to_index(((line_hz - half_width) / bin_hz).floor().max(0.0));
            let hi = to_index(((line_hz + half_width) / bin_hz).ceil()).min(len - 1);
            masked[lo..=hi].iter_mut().for_each(|m| *m = true);
            line_hz += mains;
        }
    }
    masked
}

/// Offset in bins, in `[-0.5, 0.5]`, of a tone from the bin `k` whose periodic-Hann magnitude `centre` is a local
/// maximum, from its neighbours' magnitudes: with `a` the larger neighbour over `centre`, `(2a - 1) / (1 + a)` towards
/// that neighbour (exact for a lone tone, Grandke 1983).
fn hann_peak_offset(left: f64, centre: f64, right: f64) -> f64 {
    if centre <= 0.0 {
        return 0.0;
    }
    let (ratio, sign) = if right >= left { (right / centre, 1.0) } else { (left / centre, -1.0) };
    sign * ((2.0 * ratio - 1.0) / (1.0 + ratio)).clamp(0.0, 0.5)
}

/// One harmonic peak of a candidate: its harmonic number, frequency and term `s_h / h / (cap sum 1 / h)` of the score.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ScoredLine {
    harmonic: usize,
    hz: f64,
    share: f64,
}

/// A refined candidate speed.
#[derive(Debug, Clone, PartialEq)]
struct Candidate {
    hz: f64,
    /// Harmonic fraction, in `[0, 1]`.
    score: f64,
    /// The harmonic peaks the fit used (its inliers): frequency and share of the score.
    lines: Vec<ScoredLine>,
    uncertainty_hz: Option<f64>,
}

/// One record's spectrum, prior and settings, and the steps of the search over them.
struct Search<'a> {
    spectrum: &'a WhitenedSpectrum,
    prior: SpeedPrior,
    params: &'a SpeedEstimatorValidParams,
}

impl Search<'_> {
    /// Resolution of the search comb, `bin / H`: a speed change that moves its top harmonic by one bin.
    fn comb_resolution_hz(&self) -> f64 {
        self.spectrum.bin_hz / self.params.params.search_harmonics as f64
    }

    /// The search comb (module docs, step 2) at `points` speeds `lo + i step`; 0 where fewer than
    /// [`MIN_COMB_HARMONICS`] harmonics are unmasked. Harmonic by harmonic over all speeds, so the sums of different
    /// speeds do not wait on each other.
    fn comb_scores(&self, lo: f64, step: f64, points: usize) -> Vec<f64> {
        let s = self.spectrum;
        let last = (s.len() - 1) as f64;
        let (mut sums, mut weights, mut counts) = (vec![0.0; points], vec![0.0; points], vec![0.0; points]);
        for (h, &w) in self.params.inverse_harmonics.iter().enumerate() {
            let harmonic = (h + 1) as f64;
            let (start, delta) = (harmonic * lo / s.bin_hz, harmonic * step / s.bin_hz);
            for i in 0..points {
                // Positions grow with the speed: past the spectrum here, past it for the rest too.
                let position = start + i as f64 * delta;
                if position >= last {
                    break;
                }
                // Linear between bins; masked as the nearest bin is.
                let k = to_index(position);
                let t = position - k as f64;
                let unmasked = s.unmasked[k + usize::from(t >= 0.5)];
                sums[i] += w * unmasked * (s.clipped[k] + t * (s.clipped[k + 1] - s.clipped[k]));
                weights[i] += w * unmasked;
                counts[i] += unmasked;
            }
        }
        (0..points).map(|i| if counts[i] < MIN_COMB_HARMONICS as f64 { 0.0 } else { sums[i] / weights[i] }).collect()
    }

    /// The speeds refinement starts from: the search comb's best local maxima and the peak hypotheses, without
    /// repeats (two within the comb's resolution are one).
    fn starting_points(&self) -> Vec<f64> {
        let mut points: Vec<f64> = Vec::new();
        for f in self.comb_maxima().into_iter().chain(self.peak_hypotheses()) {
            if points.iter().all(|p| (p - f).abs() > self.comb_resolution_hz()) {
                points.push(f);
            }
        }
        points
    }

    /// The best local maxima of the search comb over the prior's grid.
    fn comb_maxima(&self) -> Vec<f64> {
        let (lo, hi) = (self.prior.low.hz(), self.prior.high.hz());
        let points = to_index(((hi - lo) / self.comb_resolution_hz()).ceil()).clamp(2, MAX_SEARCH_POINTS);
        let step = (hi - lo) / (points - 1) as f64;
        let scores = self.comb_scores(lo, step, points);
        let mut maxima: Vec<usize> = (0..points)
            .filter(|&i| {
                (i == 0 || scores[i] >= scores[i - 1])
                    && (i + 1 == points || scores[i] > scores[i + 1])
                    && scores[i] > 0.0
            })
            .collect();
        maxima.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
        maxima.truncate(SEARCH_CANDIDATES);
        if maxima.is_empty() {
            maxima.push(scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i));
        }
        maxima.into_iter().map(|i| lo + i as f64 * step).collect()
    }

    /// Speeds implied by the strongest unmasked local maxima within the prior's 1x, 2x and 3x ranges.
    fn peak_hypotheses(&self) -> Vec<f64> {
        let s = self.spectrum;
        let mut speeds = Vec::new();
        for h in 1..=3 {
            let lo = to_index((h as f64 * self.prior.low.hz() / s.bin_hz).floor()).max(1);
            let hi = to_index((h as f64 * self.prior.high.hz() / s.bin_hz).ceil()).min(s.len() - 2);
            let mut peaks: Vec<usize> = (lo..=hi)
                .filter(|&k| {
                    let m = &s.power;
                    !s.masked[k] && m[k] >= m[k - 1] && m[k] > m[k + 1] && s.excess_ln[k] >= self.params.detect_ln
                })
                .collect();
            peaks.sort_by(|&a, &b| s.power[b].total_cmp(&s.power[a]));
            for &k in peaks.iter().take(PEAK_HYPOTHESES) {
                let offset = s.peak_offset(k);
                let hz = (k as f64 + offset) * s.bin_hz / h as f64;
                if self.prior.contains_hz(hz) {
                    speeds.push(hz);
                }
            }
        }
        speeds
    }

    /// The gated harmonic fit around `f0` (module docs, step 3): once with gates that widen by the comb's resolution
    /// per harmonic, then again around that fit with gates that widen by its own standard error (at least a tenth of
    /// the resolution), which reaches the high harmonics the first fit's speed was too coarse to gate; the better
    /// scoring of the two.
    fn refine(&self, f0: f64) -> Candidate {
        let resolution = self.comb_resolution_hz();
        let first = self.gated_fit(f0, resolution);
        let Some(uncertainty) = first.uncertainty_hz else { return first };
        let second = self.gated_fit(first.hz, uncertainty.clamp(0.1 * resolution, resolution));
        if second.score > first.score {
            second
        } else {
            first
        }
    }

    /// One gated fit around `f0`: harmonic `h`'s peak is looked for within `h gate_per_harmonic + 0.3` bins.
    fn gated_fit(&self, f0: f64, gate_per_harmonic: f64) -> Candidate {
        let s = self.spectrum;
        let mut peaks = Vec::new();
        let mut available = 0.0;
        for h in 1..=self.params.params.refine_harmonics {
            let hz = h as f64 * f0;
            match s.masked_at(hz) {
                None => break,
                Some(true) => continue,
                Some(false) => available += 1.0 / h as f64,
            }
            let gate_hz = h as f64 * gate_per_harmonic + GATE_BINS * s.bin_hz;
            if let Some(peak) = s.peak_near(hz, gate_hz, self.params.detect_ln) {
                peaks.push((h as f64, peak));
            }
        }
        fit_harmonics(&peaks, f0, INLIER_BINS * s.bin_hz, available * self.params.cap_ln)
    }

    /// The best candidate, or its half or third when those explain their own harmonics too (module docs, step 4);
    /// with the subharmonic candidates refined on the way.
    fn octave_guard(&self, best: Candidate) -> (Candidate, Vec<Candidate>) {
        let mut refined = Vec::new();
        let top_line_hz = best.lines.iter().map(|line| line.hz).fold(0.0, f64::max);
        for k in [2, 3] {
            let f = best.hz / k as f64;
            if !self.prior.contains_hz(f) {
                continue;
            }
            let sub = self.refine(f);
            refined.push(sub.clone());
            if self.explains_own_harmonics(sub.hz, k, top_line_hz) {
                return (sub, refined);
            }
        }
        (best, refined)
    }

    /// Whether the harmonics of `f0` that are not multiples of `k` stand, on average, at least
    /// [`OCTAVE_EVIDENCE_RATIO`] as high above their background (in `ln` of the ratio, absent harmonics 0, each at
    /// most [`OCTAVE_LEVEL_CAP`] caps) as those that are, counting the harmonics up to the highest line the candidate
    /// `k f0` fits (beyond it there is nothing to compare). Levels, not the comb's clipped strengths: a machine's
    /// weak half-order lines (looseness, rubs) 20 dB below its integer harmonics do not make its speed half as fast,
    /// while the odd harmonics of a speed whose fundamental is missing stand as high as the even ones.
    fn explains_own_harmonics(&self, f0: f64, k: usize, top_line_hz: f64) -> bool {
        let s = self.spectrum;
        let gate_hz = INLIER_BINS * s.bin_hz;
        let (mut own, mut own_count, mut shared, mut shared_count) = (0.0, 0, 0.0, 0);
        for h in 1..=self.params.params.refine_harmonics * k {
            let hz = h as f64 * f0;
            if hz > top_line_hz + gate_hz {
                break;
            }
            match s.masked_at(hz) {
                None => break,
                Some(true) => continue,
                Some(false) => {}
            }
            let level_cap = OCTAVE_LEVEL_CAP * s.cap_ln;
            let present = s.peak_near(hz, gate_hz, self.params.detect_ln).map_or(0.0, |p| p.level.min(level_cap));
            if h % k == 0 {
                shared += present;
                shared_count += 1;
            } else {
                own += present;
                own_count += 1;
            }
        }
        shared > 0.0 && own_count > 0 && own / own_count as f64 >= OCTAVE_EVIDENCE_RATIO * shared / shared_count as f64
    }

    /// `rival`'s score without the lines `best` fits as a different harmonic (a line is the same within a quarter
    /// bin): a comb that re-explains the winner's lines under other harmonic numbers, like 3/2 of a speed whose
    /// fundamental is missing, rivals nothing, while a near-comb that claims the winner's low harmonics as its own
    /// low harmonics competes for them.
    fn rival_score(&self, rival: &Candidate, best: &Candidate) -> f64 {
        let same = INLIER_BINS * self.spectrum.bin_hz;
        let re_explained = |line: &ScoredLine| {
            best.lines.iter().any(|own| own.harmonic != line.harmonic && (line.hz - own.hz).abs() <= same)
        };
        rival.lines.iter().filter(|line| !re_explained(line)).map(|line| line.share).sum()
    }

    /// Two speeds are different answers when they are more than the comb's resolution apart and neither is within a
    /// quarter bin (the inlier tolerance) of 2 or 3 times the other.
    fn is_different_speed(&self, a: f64, b: f64) -> bool {
        if (a - b).abs() <= self.comb_resolution_hz() {
            return false;
        }
        let related = INLIER_BINS * self.spectrum.bin_hz;
        ![2.0, 3.0].iter().any(|k| (a - k * b).abs() <= related || (b - k * a).abs() <= related)
    }
}

/// Robust weighted fit of `f0` to harmonic peaks `(h, peak)`: weighted median of `f_h / h` (weights `h s_h`), inliers
/// within `inlier_hz` of `h` times it, least squares `sum s h f / sum s h^2`, inliers again around the fit, least
/// squares again. `available` is `cap sum 1 / h` over the unmasked harmonics, the score's denominator.
fn fit_harmonics(peaks: &[(f64, HarmonicPeak)], f0: f64, inlier_hz: f64, available: f64) -> Candidate {
    let none = Candidate { hz: f0, score: 0.0, lines: Vec::new(), uncertainty_hz: None };
    let Some(median) = weighted_median(peaks.iter().map(|(h, p)| (p.hz / h, h * p.strength))) else {
        return none;
    };
    let inliers = |centre: f64| -> Vec<(f64, HarmonicPeak)> {
        peaks.iter().copied().filter(|(h, p)| (p.hz - h * centre).abs() <= inlier_hz).collect()
    };
    let least_squares = |set: &[(f64, HarmonicPeak)]| -> f64 {
        let num: f64 = set.iter().map(|(h, p)| p.strength * h * p.hz).sum();
        let den: f64 = set.iter().map(|(h, p)| p.strength * h * h).sum();
        num / den
    };
    let first = inliers(median);
    if first.is_empty() {
        return none;
    }
    let hz = least_squares(&first);
    let set = inliers(hz);
    if set.is_empty() || available <= 0.0 {
        return none;
    }
    let hz = least_squares(&set);
    let lines: Vec<ScoredLine> = set
        .iter()
        .map(|(h, p)| ScoredLine { harmonic: to_index(*h), hz: p.hz, share: p.strength / h / available })
        .collect();
    let score = lines.iter().map(|line| line.share).sum::<f64>().clamp(0.0, 1.0);
    let uncertainty_hz = (set.len() >= 2).then(|| {
        let residual: f64 = set.iter().map(|(h, p)| p.strength * (p.hz - h * hz).powi(2)).sum();
        let den: f64 = set.iter().map(|(h, p)| p.strength * h * h).sum();
        (residual / den / (set.len() - 1) as f64).sqrt()
    });
    Candidate { hz, score, lines, uncertainty_hz }
}

/// The value at which the cumulative weight reaches half the total; `None` without positive weight.
fn weighted_median(values: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let mut pairs: Vec<(f64, f64)> = values.filter(|(_, w)| *w > 0.0).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|(_, w)| w).sum();
    let mut cumulative = 0.0;
    pairs
        .iter()
        .find(|(_, w)| {
            cumulative += w;
            cumulative >= total / 2.0
        })
        .map(|(v, _)| *v)
}

/// The speed of one window of a record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowSpeed {
    pub start_s: f64,
    pub rpm: f64,
    pub confidence: f64,
    pub confident: bool,
}

/// The speed over consecutive windows of a record, and how far it departs from its median.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedDrift {
    pub window_s: f64,
    pub windows: Vec<WindowSpeed>,
    /// Median over the confident windows; `None` when none is.
    pub median_rpm: Option<f64>,
    /// Second largest `|rpm - median| / median` over the confident windows (the largest with only two); `None` with
    /// fewer than two confident windows.
    pub drift_fraction: Option<f64>,
}

impl SpeedDrift {
    /// Whether the drift exceeds `tolerance_fraction` (for diagnosis: the model's line tolerance, the slip its
    /// features absorb; 0.0176 for the shipped model).
    pub fn varies(&self, tolerance_fraction: f64) -> bool {
        self.drift_fraction.is_some_and(|d| d > tolerance_fraction)
    }

    /// The drift over `windows` (each `window_s` long, in order), for a caller that estimated each window itself
    /// (the diagnosis, from the transforms of its windows' envelope spectra); `None` for fewer than two windows.
    pub fn from_windows(window_s: f64, windows: Vec<WindowSpeed>) -> Option<Self> {
        if windows.len() < 2 {
            return None;
        }
        let mut confident: Vec<f64> = windows.iter().filter(|w| w.confident).map(|w| w.rpm).collect();
        confident.sort_by(f64::total_cmp);
        let median_rpm = (!confident.is_empty()).then(|| {
            let m = confident.len() / 2;
            if confident.len() % 2 == 1 {
                confident[m]
            } else {
                (confident[m - 1] + confident[m]) / 2.0
            }
        });
        let drift_fraction = median_rpm.filter(|_| confident.len() >= 2).map(|median| {
            let mut departures: Vec<f64> = confident.iter().map(|r| (r - median).abs() / median).collect();
            departures.sort_by(|a, b| b.total_cmp(a));
            departures[1]
        });
        Some(SpeedDrift { window_s, windows, median_rpm, drift_fraction })
    }
}

/// The speed of each whole `window_s` window of `samples`; `None` when fewer than two windows fit.
pub fn estimate_speed_drift(
    samples: &[f64],
    sample_rate: SampleRate,
    prior: SpeedPrior,
    params: &SpeedEstimatorValidParams,
    window_s: f64,
) -> Result<Option<SpeedDrift>, SpeedError> {
    if !(window_s.is_finite() && window_s > 0.0) {
        return Err(SpeedError::DriftWindow { window_s });
    }
    let window = to_index((window_s * sample_rate.hz()).round());
    if window == 0 || samples.len() / window < 2 {
        return Ok(None);
    }
    let windows = samples
        .chunks_exact(window)
        .enumerate()
        .map(|(i, chunk)| {
            let estimate = estimate_shaft_speed(chunk, sample_rate, prior, params)?;
            Ok(WindowSpeed::of((i * window) as f64 / sample_rate.hz(), &estimate))
        })
        .collect::<Result<Vec<_>, SpeedError>>()?;
    Ok(SpeedDrift::from_windows(window_s, windows))
}

impl WindowSpeed {
    /// The speed of the window starting at `start_s`, from its estimate.
    pub fn of(start_s: f64, estimate: &SpeedEstimate) -> Self {
        Self { start_s, rpm: estimate.speed.rpm(), confidence: estimate.confidence, confident: estimate.confident }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;

    /// `|sum_t w_t (x_t - mean) e^{-i 2 pi k t / n}|` with the periodic Hann window applied to the record: the
    /// textbook definition, O(n) per bin.
    fn naive_hann_magnitude(x: &[f64], k: usize) -> f64 {
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n as f64;
        let sum: Complex64 = x
            .iter()
            .enumerate()
            .map(|(t, &v)| {
                let w = 0.5 * (1.0 - (TAU * t as f64 / n as f64).cos());
                Complex64::from_polar(w * (v - mean), -TAU * ((k * t) % n) as f64 / n as f64)
            })
            .sum();
        sum.norm()
    }

    /// The one-sided DFT of `x` as given (no scaling, mean included).
    fn plain_rfft(x: &[f64]) -> Vec<Complex64> {
        let plan = FftPlanCache::global().real_forward(x.len());
        let mut input = x.to_vec();
        let mut output = plan.make_output_vec();
        plan.process(&mut input, &mut output).unwrap();
        output
    }

    #[test]
    fn hann_in_the_spectrum_matches_the_windowed_record_for_many_lengths() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in (16..=80).chain([127, 128, 255, 1000, 1009]) {
            let x: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0) + 1.5).collect();
            let rfft = plain_rfft(&x);
            // hann_powers divides the bins by a power of two near the largest one it reads.
            let largest = rfft[1..].iter().fold(0.0_f64, |m, b| m.max(b.re.abs()).max(b.im.abs()));
            let scale = power_of_two_scale(largest);
            let fast = hann_powers(&rfft, n, n / 2);
            for (k, &p) in fast.iter().enumerate() {
                let (m, slow) = (p.sqrt() * scale, naive_hann_magnitude(&x, k));
                assert!((m - slow).abs() <= 1e-10 * (1.0 + slow), "n = {n}, bin {k}: {m} vs {slow}");
            }
            // The estimator's own transform gives the same powers: its scale is undone by hann_powers' own.
            let own = hann_powers(record_rfft(&x, &mut RfftBuffers::default()).unwrap(), n, n / 2);
            assert!(own.iter().zip(&fast).all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + b)), "n = {n}");
        }
    }

    /// The search comb at one speed, harmonic by harmonic as the module docs define it.
    fn naive_comb(spectrum: &WhitenedSpectrum, f0: f64, harmonics: usize) -> f64 {
        let (mut sum, mut weights, mut count) = (0.0, 0.0, 0);
        for h in 1..=harmonics {
            let hz = h as f64 * f0;
            match spectrum.masked_at(hz) {
                None => break,
                Some(true) => continue,
                Some(false) => {
                    let position = hz / spectrum.bin_hz;
                    let (k, t) = (position.floor() as usize, position.fract());
                    let reading = spectrum.clipped[k] * (1.0 - t) + spectrum.clipped[k + 1] * t;
                    sum += reading / h as f64;
                    weights += 1.0 / h as f64;
                    count += 1;
                }
            }
        }
        if count < MIN_COMB_HARMONICS {
            0.0
        } else {
            sum / weights
        }
    }

    #[test]
    fn search_comb_matches_the_comb_evaluated_speed_by_speed() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let params = SpeedEstimatorParams::default().mains_hz(vec![50.0, 60.0]).check().unwrap();
        for (n, fs) in [(12_000, 12_000.0), (7_919, 12_000.0), (20_000, 48_000.0)] {
            let f0 = rng.random_range(20.0..40.0);
            let x: Vec<f64> = (0..n)
                .map(|t| {
                    let time = t as f64 / fs;
                    (1..=12).map(|h| (TAU * h as f64 * f0 * time).sin()).sum::<f64>() + rng.random_range(-2.0..2.0)
                })
                .collect();
            let rate = SampleRate::new(fs).unwrap();
            let prior = SpeedPrior::from_rpm(900.0, 3000.0).unwrap();
            let f_max = (params.params.refine_harmonics as f64 * prior.high.hz()).min(0.95 * rate.nyquist_hz());
            let spectrum = WhitenedSpectrum::new(&plain_rfft(&x), n, rate, f_max, &params).unwrap();
            let search = Search { spectrum: &spectrum, prior, params: &params };
            let (lo, step, points) = (prior.low.hz(), 0.013, 1500);
            let fast = search.comb_scores(lo, step, points);
            for (i, &score) in fast.iter().enumerate() {
                let slow = naive_comb(&spectrum, lo + i as f64 * step, params.params.search_harmonics);
                assert!((score - slow).abs() < 1e-12, "n = {n}, point {i}: {score} vs {slow}");
            }
        }
    }

    #[test]
    fn hann_peak_offset_is_exact_for_a_lone_tone() {
        let n = 1024;
        for offset in [-0.5, -0.37, -0.2, -0.05, 0.0, 0.11, 0.25, 0.4, 0.49] {
            let k = 100.0;
            let x: Vec<f64> = (0..n).map(|t| (TAU * (k + offset) * t as f64 / n as f64 + 0.3).cos()).collect();
            let m: Vec<f64> = hann_powers(&plain_rfft(&x), n, n / 2).iter().map(|p| p.sqrt()).collect();
            let peak = (1..n / 2).max_by(|&a, &b| m[a].total_cmp(&m[b])).unwrap();
            let found = peak as f64 + hann_peak_offset(m[peak - 1], m[peak], m[peak + 1]);
            // Exact but for the leakage of the tone's negative-frequency image, a few 1e-4 bins at bin 100.
            assert!((found - (k + offset)).abs() < 1e-3, "offset {offset}: found {found}");
        }
    }

    #[test]
    fn block_median_background_is_the_block_medians_joined_by_straight_lines() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for (len, block) in [(8, 8), (9, 8), (40, 8), (41, 8), (333, 8), (333, 20), (1325, 20)] {
            let m: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
            let background = block_median_background(&m, block as f64);
            let blocks: Vec<(f64, f64)> = m
                .chunks(block)
                .enumerate()
                .map(|(i, chunk)| {
                    let mut sorted = chunk.to_vec();
                    sorted.sort_by(f64::total_cmp);
                    ((i * block) as f64 + (chunk.len() - 1) as f64 / 2.0, sorted[sorted.len() / 2])
                })
                .collect();
            for (k, &b) in background.iter().enumerate() {
                let x = k as f64;
                let expected = match blocks.iter().position(|&(c, _)| c > x) {
                    Some(0) => blocks[0].1,
                    None => blocks[blocks.len() - 1].1,
                    Some(j) => {
                        let ((c0, m0), (c1, m1)) = (blocks[j - 1], blocks[j]);
                        m0 + (m1 - m0) * (x - c0) / (c1 - c0)
                    }
                };
                assert!((b - expected).abs() < 1e-12, "len {len}, block {block}, bin {k}: {b} vs {expected}");
            }
        }
    }

    #[test]
    fn supply_mask_covers_each_harmonic_and_its_drift() {
        let masked = mains_mask(1300, 1.0, &[60.0]);
        for k in 1..=21 {
            let line = 60 * k;
            let half = 2 + (0.002 * line as f64).ceil() as usize;
            assert!((line - half..=line + half).all(|b| masked[b]), "harmonic {k}");
            assert!(!masked[line - half - 2] && !masked[line + half + 2], "harmonic {k} too wide");
        }
        assert!(mains_mask(100, 1.0, &[]).iter().all(|m| !m));
    }

    #[test]
    fn weighted_median_takes_the_half_weight_point() {
        assert_eq!(weighted_median([(3.0, 1.0), (1.0, 1.0), (2.0, 1.0)].into_iter()), Some(2.0));
        assert_eq!(weighted_median([(1.0, 5.0), (2.0, 1.0), (3.0, 1.0)].into_iter()), Some(1.0));
        assert_eq!(weighted_median([(1.0, 0.0)].into_iter()), None);
    }
}
