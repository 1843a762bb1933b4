//! Vibration severity beside the fault class: broadband velocity r.m.s. in the ISO band, peak and r.m.s.
//! acceleration, and the ISO 20816-3 evaluation zone for a machine group. Pure and synchronous.
//!
//! **Velocity by frequency-domain integration.** The record (converted to m/s² from its stated unit) has its mean
//! removed and is multiplied by a periodic Hann window; its real FFT `A[k]` at `f_k = k fs / n` is divided by
//! `j 2 pi f_k`, and Parseval's sum over the bins with `band_low_hz <= f_k <= band_high_hz` (edges included) gives
//! the band's mean-square velocity, `sum_k c_k |A[k]|^2 / (2 pi f_k)^2 / (n^2 mean(w^2))` with `c_k = 2` for the
//! one-sided bins. Dividing by `mean(w^2)` (the window's power) makes the estimate unbiased for steady vibration.
//!
//! Why the window: the FFT treats the record as periodic, so the jump between its last and first samples is a step
//! whose spectrum falls as `1/f`; integration multiplies that by another `1/f`, which piles the step's energy just
//! above the band's low edge. For a random record that leak is a few % of the velocity; the Hann taper removes it.
//! The price is at the edges: the window spreads a tone over about four bins (its main lobe), so a tone within two
//! bins (`2 fs / n` Hz) of an edge is counted in part (a bin-centred tone exactly on an edge keeps 5/6 of its power)
//! and one five bins outside still leaves under 0.5 % of its velocity in the band, as if the band filter had a
//! skirt a few bins wide (0.5 Hz wide on a 10 s record). Records longer than [`MAX_SEGMENT_SAMPLES`] are cut into equal
//! segments whose band powers are averaged (weighted by length), which bounds memory.
//!
//! Acceleration r.m.s. and peak (the largest absolute value) are of the whole band as recorded, mean removed, in the
//! record's own unit.

use serde::{Deserialize, Serialize};

use crate::domain::SampleRate;
use crate::dsp::FftPlanCache;

/// The band of ISO 20816-3's broadband velocity for machines running above 600 r/min.
pub const ISO_BAND_HZ: [f64; 2] = [10.0, 1000.0];
/// Standard acceleration of gravity, for records in g.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;
/// Longest stretch transformed at once (about 8 MiB of samples); longer records are averaged over segments.
pub const MAX_SEGMENT_SAMPLES: usize = 1 << 20;
/// A record must last this many periods of the band's low edge, so that edge is resolved by several bins.
pub const MIN_PERIODS_OF_LOW_EDGE: f64 = 5.0;

/// The standard's caveat, carried by every answer.
pub const ISO_NOTE: &str = "ISO 20816-3 zone limits apply to broadband r.m.s. velocity (10-1000 Hz; 2-1000 Hz below \
     600 r/min) measured on the bearing housings or pedestals of machines above 15 kW running at 120-30 000 r/min, in \
     steady operation at rated speed and load, in the directions and at the places the standard states; a record \
     from elsewhere or in other conditions gives an indication, not an evaluation under the standard";

/// Errors that make a severity impossible to compute; each names what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeverityError {
    #[error("units '{given}': expected g or m_s2")]
    UnknownUnit { given: String },
    #[error(
        "iso_group '{given}': expected 1 (group 1, rigid), 2 (group 1, flexible), 3 (group 2, rigid) or 4 (group 2, \
         flexible)"
    )]
    UnknownIsoGroup { given: String },
    #[error("velocity band {low_hz} Hz to {high_hz} Hz: the edges must be finite with 0 < low < high")]
    Band { low_hz: f64, high_hz: f64 },
    #[error(
        "sample rate {sample_rate_hz} Hz does not reach the velocity band's {high_hz} Hz edge; a sample rate above \
         {min_rate_hz} Hz is needed"
    )]
    SampleRateTooLow { sample_rate_hz: f64, high_hz: f64, min_rate_hz: f64 },
    #[error(
        "the record lasts {duration_s:.3} s ({samples} samples); velocity down to {low_hz} Hz needs at least \
         {min_duration_s:.3} s"
    )]
    TooShort { samples: usize, duration_s: f64, low_hz: f64, min_duration_s: f64 },
    #[error("acceleration sample {index} is {value}; every sample must be finite")]
    NonFinite { index: usize, value: f64 },
    /// The FFT library rejected a call; buffers are sized from the plan, so this means a bug here, not bad input.
    #[error("FFT failed: {detail}")]
    Fft { detail: String },
}

/// The unit a record's acceleration is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AccelerationUnit {
    /// Standard gravity, 9.80665 m/s².
    #[serde(rename = "g")]
    G,
    #[serde(rename = "m_s2")]
    MetresPerSecondSquared,
}

impl AccelerationUnit {
    pub fn as_str(self) -> &'static str {
        match self {
            AccelerationUnit::G => "g",
            AccelerationUnit::MetresPerSecondSquared => "m_s2",
        }
    }

    /// Metres per second squared in one of this unit.
    pub fn to_m_s2(self) -> f64 {
        match self {
            AccelerationUnit::G => STANDARD_GRAVITY_M_S2,
            AccelerationUnit::MetresPerSecondSquared => 1.0,
        }
    }
}

impl std::str::FromStr for AccelerationUnit {
    type Err = SeverityError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.trim() {
            "g" => Ok(AccelerationUnit::G),
            "m_s2" => Ok(AccelerationUnit::MetresPerSecondSquared),
            other => Err(SeverityError::UnknownUnit { given: other.to_string() }),
        }
    }
}

/// A machine class of ISO 20816-3 (the same classes and limits as ISO 10816-3:2009, Annex A), numbered in the
/// order of the standard's tables: group 1 (large machines, 300 kW to 50 MW, or electrical machines with shaft
/// height 315 mm and more) and group 2 (medium machines, 15 kW to 300 kW, or shaft height 160-315 mm), each on
/// rigid or flexible support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum IsoGroup {
    /// `1`: group 1, rigid support.
    LargeRigid,
    /// `2`: group 1, flexible support.
    LargeFlexible,
    /// `3`: group 2, rigid support.
    MediumRigid,
    /// `4`: group 2, flexible support.
    MediumFlexible,
}

impl IsoGroup {
    pub const ALL: [IsoGroup; 4] =
        [IsoGroup::LargeRigid, IsoGroup::LargeFlexible, IsoGroup::MediumRigid, IsoGroup::MediumFlexible];

    pub fn number(self) -> u8 {
        match self {
            IsoGroup::LargeRigid => 1,
            IsoGroup::LargeFlexible => 2,
            IsoGroup::MediumRigid => 3,
            IsoGroup::MediumFlexible => 4,
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            IsoGroup::LargeRigid => "ISO 20816-3 group 1 (300 kW-50 MW), rigid support",
            IsoGroup::LargeFlexible => "ISO 20816-3 group 1 (300 kW-50 MW), flexible support",
            IsoGroup::MediumRigid => "ISO 20816-3 group 2 (15-300 kW), rigid support",
            IsoGroup::MediumFlexible => "ISO 20816-3 group 2 (15-300 kW), flexible support",
        }
    }

    /// The zone boundaries A/B, B/C and C/D in mm/s r.m.s.
    pub fn zone_limits_mm_s(self) -> [f64; 3] {
        match self {
            IsoGroup::LargeRigid | IsoGroup::MediumFlexible => [2.3, 4.5, 7.1],
            IsoGroup::LargeFlexible => [3.5, 7.1, 11.0],
            IsoGroup::MediumRigid => [1.4, 2.8, 4.5],
        }
    }

    /// The zone of a velocity; a value on a boundary is in the higher zone.
    pub fn zone(self, velocity_rms_mm_s: f64) -> Zone {
        let [ab, bc, cd] = self.zone_limits_mm_s();
        match velocity_rms_mm_s {
            v if v < ab => Zone::A,
            v if v < bc => Zone::B,
            v if v < cd => Zone::C,
            _ => Zone::D,
        }
    }
}

impl TryFrom<u8> for IsoGroup {
    type Error = SeverityError;
    fn try_from(n: u8) -> Result<Self, Self::Error> {
        IsoGroup::ALL
            .into_iter()
            .find(|g| g.number() == n)
            .ok_or(SeverityError::UnknownIsoGroup { given: n.to_string() })
    }
}

impl From<IsoGroup> for u8 {
    fn from(g: IsoGroup) -> u8 {
        g.number()
    }
}

impl std::str::FromStr for IsoGroup {
    type Err = SeverityError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let unknown = || SeverityError::UnknownIsoGroup { given: text.trim().to_string() };
        text.trim().parse::<u8>().map_err(|_| unknown()).and_then(|n| IsoGroup::try_from(n).map_err(|_| unknown()))
    }
}

/// ISO 20816-3 evaluation zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Zone {
    /// Newly commissioned machines.
    A,
    /// Acceptable for unrestricted long-term operation.
    B,
    /// Not acceptable for long-term operation; may run for a limited time until remedial action.
    C,
    /// Severe enough to cause damage.
    D,
}

impl Zone {
    pub fn meaning(self) -> &'static str {
        match self {
            Zone::A => "newly commissioned machine",
            Zone::B => "acceptable for unrestricted long-term operation",
            Zone::C => "unsatisfactory for long-term operation: plan remedial action",
            Zone::D => "severe enough to cause damage",
        }
    }
}

/// How severe a record's vibration is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Severity {
    /// Velocity r.m.s. in `band_hz`, mm/s.
    pub velocity_rms_mm_s: f64,
    /// The velocity band's edges, Hz (both included).
    pub band_hz: [f64; 2],
    /// Acceleration r.m.s. of the whole record (mean removed), in `unit`.
    pub acceleration_rms: f64,
    /// Largest absolute acceleration (mean removed), in `unit`.
    pub acceleration_peak: f64,
    pub unit: AccelerationUnit,
    /// The zone, with a machine group.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zone: Option<Zone>,
    /// The A/B, B/C and C/D boundaries the zone was read against, mm/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zone_limits_mm_s: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iso_group: Option<IsoGroup>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iso_group_description: Option<&'static str>,
    pub note: &'static str,
}

/// What a record's severity is computed with: its acceleration unit and the machine's ISO group, gathered in one
/// place from wherever a caller states them (a request's `units` and `iso_group`, the CLI's `--units` and
/// `--iso-group`, a machine's `sensor_unit` and `iso_group`). [`SeverityInputs::or`] fills what one source leaves
/// out from the next, so a new source is one more `.or(...)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeverityInputs {
    pub unit: Option<AccelerationUnit>,
    pub iso_group: Option<IsoGroup>,
}

impl SeverityInputs {
    pub fn new(unit: Option<AccelerationUnit>, iso_group: Option<IsoGroup>) -> Self {
        Self { unit, iso_group }
    }

    /// These values, and where they state none, those of `fallback` (a request's before its machine's).
    pub fn or(self, fallback: SeverityInputs) -> Self {
        Self { unit: self.unit.or(fallback.unit), iso_group: self.iso_group.or(fallback.iso_group) }
    }

    /// The settings to compute severity with (the ISO band), `None` without a unit: a record in unknown units has
    /// no velocity.
    pub fn analysis(self) -> Option<SeverityAnalysis> {
        // The ISO band is a valid band: no check can fail.
        self.unit.map(|unit| SeverityAnalysis { params: SeverityParams::new(unit).iso_group(self.iso_group) })
    }
}

/// Unchecked severity settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeverityParams {
    pub unit: AccelerationUnit,
    pub iso_group: Option<IsoGroup>,
    /// Velocity band, Hz; default [`ISO_BAND_HZ`] (the standard uses 2-1000 Hz for machines below 600 r/min).
    pub band_hz: [f64; 2],
}

impl SeverityParams {
    pub fn new(unit: AccelerationUnit) -> Self {
        Self { unit, iso_group: None, band_hz: ISO_BAND_HZ }
    }

    pub fn iso_group(mut self, iso_group: Option<IsoGroup>) -> Self {
        self.iso_group = iso_group;
        self
    }

    pub fn band_hz(mut self, low_hz: f64, high_hz: f64) -> Self {
        self.band_hz = [low_hz, high_hz];
        self
    }

    pub fn check(self) -> Result<SeverityAnalysis, SeverityError> {
        let [low_hz, high_hz] = self.band_hz;
        if !(low_hz.is_finite() && high_hz.is_finite() && low_hz > 0.0 && low_hz < high_hz) {
            return Err(SeverityError::Band { low_hz, high_hz });
        }
        Ok(SeverityAnalysis { params: self })
    }
}

/// Checked severity settings: [`SeverityAnalysis::run`] computes a record's [`Severity`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeverityAnalysis {
    params: SeverityParams,
}

impl SeverityAnalysis {
    pub fn params(&self) -> SeverityParams {
        self.params
    }

    /// The severity of `acceleration` (in the unit of the settings) sampled at `sample_rate`. See the module docs.
    pub fn run(&self, acceleration: &[f64], sample_rate: SampleRate) -> Result<Severity, SeverityError> {
        let p = self.params;
        let [low_hz, high_hz] = p.band_hz;
        let fs = sample_rate.hz();
        if high_hz >= sample_rate.nyquist_hz() {
            return Err(SeverityError::SampleRateTooLow { sample_rate_hz: fs, high_hz, min_rate_hz: 2.0 * high_hz });
        }
        let min_duration_s = MIN_PERIODS_OF_LOW_EDGE / low_hz;
        let duration_s = acceleration.len() as f64 / fs;
        if duration_s < min_duration_s {
            return Err(SeverityError::TooShort { samples: acceleration.len(), duration_s, low_hz, min_duration_s });
        }
        if let Some(index) = acceleration.iter().position(|v| !v.is_finite()) {
            return Err(SeverityError::NonFinite { index, value: acceleration[index] });
        }
        let (acceleration_rms, acceleration_peak) = rms_and_peak(acceleration);
        let velocity_ms2 = band_velocity_mean_square(acceleration, fs, p.band_hz, p.unit.to_m_s2())?;
        let velocity_rms_mm_s = velocity_ms2.sqrt() * 1000.0;
        Ok(Severity {
            velocity_rms_mm_s,
            band_hz: p.band_hz,
            acceleration_rms,
            acceleration_peak,
            unit: p.unit,
            zone: p.iso_group.map(|g| g.zone(velocity_rms_mm_s)),
            zone_limits_mm_s: p.iso_group.map(IsoGroup::zone_limits_mm_s),
            iso_group: p.iso_group,
            iso_group_description: p.iso_group.map(IsoGroup::description),
            note: ISO_NOTE,
        })
    }
}

/// R.m.s. and largest absolute value of the record about its mean.
fn rms_and_peak(samples: &[f64]) -> (f64, f64) {
    let n = samples.len() as f64;
    let mean = samples.iter().sum::<f64>() / n;
    let (sum_sq, peak) = samples.iter().fold((0.0, 0.0f64), |(s, p), &x| {
        let d = x - mean;
        (s + d * d, p.max(d.abs()))
    });
    ((sum_sq / n).sqrt(), peak)
}

/// Mean-square velocity (m²/s²) in `band_hz` of the whole record: the length-weighted mean over equal segments of
/// at most [`MAX_SEGMENT_SAMPLES`].
fn band_velocity_mean_square(samples: &[f64], fs: f64, band_hz: [f64; 2], to_m_s2: f64) -> Result<f64, SeverityError> {
    let n = samples.len();
    let segments = n.div_ceil(MAX_SEGMENT_SAMPLES).max(1);
    let mut weighted = 0.0;
    for i in 0..segments {
        let segment = &samples[i * n / segments..(i + 1) * n / segments];
        weighted += segment.len() as f64 * segment_velocity_mean_square(segment, fs, band_hz, to_m_s2)?;
    }
    Ok(weighted / n as f64)
}

/// The periodic Hann window of length `n`, `0.5 - 0.5 cos(2 pi i / n)` (scipy's `hann(n, sym=False)`).
fn hann(n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
}

/// One segment's mean-square band velocity by the windowed periodogram divided by `(2 pi f)^2`.
fn segment_velocity_mean_square(
    segment: &[f64],
    fs: f64,
    [low_hz, high_hz]: [f64; 2],
    to_m_s2: f64,
) -> Result<f64, SeverityError> {
    let n = segment.len();
    let mean = segment.iter().sum::<f64>() / n as f64;
    let fft = FftPlanCache::global().real_forward(n);
    let mut input: Vec<f64> = segment.iter().zip(hann(n)).map(|(&x, w)| (x - mean) * to_m_s2 * w).collect();
    let window_power = hann(n).map(|w| w * w).sum::<f64>() / n as f64;
    let mut spectrum = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    fft.process_with_scratch(&mut input, &mut spectrum, &mut scratch)
        .map_err(|e| SeverityError::Fft { detail: e.to_string() })?;
    let df = fs / n as f64;
    let (first, last) = band_bins(df, low_hz, high_hz, n / 2);
    let sum: f64 = (first..=last)
        .map(|k| {
            let one_sided = if 2 * k == n { 1.0 } else { 2.0 };
            let omega = std::f64::consts::TAU * k as f64 * df;
            one_sided * spectrum[k].norm_sqr() / (omega * omega)
        })
        .sum();
    Ok(sum / (n as f64 * n as f64 * window_power))
}

/// The first and last bin `k` in `1..=last_bin` with `low_hz <= k * df <= high_hz`, decided on `k * df` itself so
/// that a bin on an edge is in whatever rounding `low_hz / df` suffers.
fn band_bins(df: f64, low_hz: f64, high_hz: f64, last_bin: usize) -> (usize, usize) {
    #[allow(clippy::cast_possible_truncation, reason = "a saturating cast to a bin index, corrected by the loops")]
    let mut first = ((low_hz / df).ceil() as usize).max(1);
    while first > 1 && (first - 1) as f64 * df >= low_hz {
        first -= 1;
    }
    while (first as f64) * df < low_hz {
        first += 1;
    }
    #[allow(clippy::cast_possible_truncation, reason = "a saturating cast to a bin index, capped at last_bin")]
    let mut last = ((high_hz / df).floor() as usize).min(last_bin);
    while last < last_bin && (last + 1) as f64 * df <= high_hz {
        last += 1;
    }
    while last > 0 && (last as f64) * df > high_hz {
        last -= 1;
    }
    (first, last)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Edge bins are in exactly when `k * df` is within the band, whatever the division rounds to.
    #[test]
    fn band_edges_are_decided_on_the_bins_own_frequency() {
        for n in 1_000..3_000 {
            let df = 2_500.0 / n as f64;
            let (first, last) = band_bins(df, 10.0, 1000.0, n / 2);
            assert!(first as f64 * df >= 10.0 && (first - 1) as f64 * df < 10.0, "n {n}");
            assert!(last as f64 * df <= 1000.0 && (last + 1) as f64 * df > 1000.0, "n {n}");
        }
    }

    #[test]
    fn units_and_groups_parse_from_their_query_forms() {
        assert_eq!("g".parse::<AccelerationUnit>(), Ok(AccelerationUnit::G));
        assert_eq!("m_s2".parse::<AccelerationUnit>(), Ok(AccelerationUnit::MetresPerSecondSquared));
        assert_eq!("mm/s".parse::<AccelerationUnit>(), Err(SeverityError::UnknownUnit { given: "mm/s".into() }));
        assert_eq!("3".parse::<IsoGroup>(), Ok(IsoGroup::MediumRigid));
        assert!("5".parse::<IsoGroup>().is_err() && "x".parse::<IsoGroup>().is_err());
        assert_eq!(serde_json::to_string(&IsoGroup::LargeFlexible).unwrap(), "2");
        assert_eq!(serde_json::from_str::<IsoGroup>("4").unwrap(), IsoGroup::MediumFlexible);
        assert!(serde_json::from_str::<IsoGroup>("0").is_err());
        assert_eq!(serde_json::to_string(&AccelerationUnit::MetresPerSecondSquared).unwrap(), "\"m_s2\"");
    }

    /// Boundaries belong to the higher zone; every group's limits increase.
    #[test]
    fn zones_follow_the_limits() {
        for g in IsoGroup::ALL {
            let [ab, bc, cd] = g.zone_limits_mm_s();
            assert!(ab < bc && bc < cd);
            assert_eq!(g.zone(0.0), Zone::A);
            assert_eq!(g.zone(ab * 0.999), Zone::A);
            assert_eq!(g.zone(ab), Zone::B);
            assert_eq!(g.zone(bc), Zone::C);
            assert_eq!(g.zone(cd * 0.999), Zone::C);
            assert_eq!(g.zone(cd), Zone::D);
        }
        assert_eq!(IsoGroup::MediumRigid.zone(2.0), Zone::B);
        assert_eq!(IsoGroup::LargeFlexible.zone(2.0), Zone::A);
    }

    #[test]
    fn bad_settings_and_records_are_refused_with_the_reason() {
        assert!(SeverityParams::new(AccelerationUnit::G).band_hz(0.0, 1000.0).check().is_err());
        assert!(SeverityParams::new(AccelerationUnit::G).band_hz(100.0, 10.0).check().is_err());
        let s = SeverityParams::new(AccelerationUnit::G).check().unwrap();
        let rate = SampleRate::new(2000.0).unwrap();
        assert!(matches!(s.run(&[0.0; 4000], rate), Err(SeverityError::SampleRateTooLow { .. })));
        let rate = SampleRate::new(12_000.0).unwrap();
        assert!(matches!(s.run(&[0.0; 5000], rate), Err(SeverityError::TooShort { .. })));
        let mut x = vec![0.0; 6000];
        x[17] = f64::NAN;
        assert!(matches!(s.run(&x, rate), Err(SeverityError::NonFinite { index: 17, .. })));
    }
}
