//! The dataset spec: what to simulate, in TOML (or JSON through the service), and its built-in presets.
//!
//! A spec has shared settings (bearing, rig, contact law, duration, sample rate, seed, real healthy sources) and
//! one or more groups. A group stands for one physical "bearing" of the training set: its own spall sizes, noise,
//! unbalance and the other nuisance factors, so that leave-one-group-out validation asks whether the classifier
//! recognises a fault on a bearing it has not seen (thesis section 5.5). Each group's configurations are the
//! product of its lists (faults x speeds x loads x spans x depths); every configuration gives
//! `samples_per_configuration` records, each with its own draws of the ranged quantities.
//!
//! A ranged quantity is either a number or `[low, high]` (uniform draw per record).
//!
//! Every field, with its unit, default and meaning: `docs/dataset-spec.md` (`tests/spec_doc.rs` holds the two
//! together).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bearing::BearingGeometry;
pub use crate::bearing::BearingSpec;
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::simulation::{ContactLaw, PaderbornCondition, RigParams};

use super::DatasetError;

/// A number, or `[low, high]` drawn uniformly for every record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Draw {
    Fixed(f64),
    Uniform([f64; 2]),
}

impl Draw {
    pub fn low(self) -> f64 {
        match self {
            Draw::Fixed(v) => v,
            Draw::Uniform([lo, _]) => lo,
        }
    }

    pub fn high(self) -> f64 {
        match self {
            Draw::Fixed(v) => v,
            Draw::Uniform([_, hi]) => hi,
        }
    }

    pub fn sample<R: rand::Rng + ?Sized>(self, rng: &mut R) -> f64 {
        match self {
            Draw::Fixed(v) => v,
            Draw::Uniform([lo, hi]) if hi > lo => rng.random_range(lo..=hi),
            Draw::Uniform([lo, _]) => lo,
        }
    }

    fn check(self, field: &str, lo: f64, hi: f64, expected: &'static str) -> Result<(), DatasetError> {
        let (a, b) = (self.low(), self.high());
        for v in [a, b] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(DatasetError::field(field, expected, v.to_string()));
            }
        }
        if a > b {
            return Err(DatasetError::field(field, "[low, high] with low <= high", format!("[{a}, {b}]")));
        }
        Ok(())
    }
}

/// Which part of a healthy record may be used: the rest is kept for testing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordPart {
    #[default]
    All,
    FirstHalf,
    SecondHalf,
}

impl RecordPart {
    /// The sample range of a record of `len` samples this part covers.
    pub fn range(self, len: usize) -> std::ops::Range<usize> {
        match self {
            RecordPart::All => 0..len,
            RecordPart::FirstHalf => 0..len / 2,
            RecordPart::SecondHalf => len / 2..len,
        }
    }
}

/// A real recording of a healthy bearing, mixed into the simulated faults and cut into the healthy class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthySource {
    /// Path, relative to the spec file's folder (or to the working directory for presets and JSON specs).
    pub file: PathBuf,
    #[serde(default)]
    pub channel: Option<String>,
    /// Needed when the file does not carry its rate (CWRU files do not).
    #[serde(default)]
    pub sample_rate_hz: Option<f64>,
    /// Shaft speed of the recording; records are mixed with the source closest in speed.
    pub rpm: f64,
    /// Which half of the time range may be used (the rest is kept for testing).
    #[serde(default)]
    pub part: RecordPart,
    /// Start of the time range used, seconds from the record's start (default: its start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_s: Option<f64>,
    /// End of the time range used, seconds from the record's start (default: its end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
}

/// One group of simulated bearings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    pub name: String,
    /// Fault kinds: `outer_race`, `inner_race`, `ball`.
    pub faults: Vec<FaultLabel>,
    pub speeds_rpm: Vec<f64>,
    pub static_loads_n: Vec<f64>,
    /// Spall spans in degrees (on the race for race spalls, on the ball for ball spalls).
    pub spans_deg: Vec<f64>,
    /// Depths as fractions of the geometric maximum.
    pub depth_ratios: Vec<f64>,
    /// Outer race spall positions, degrees from the load zone's centre (0 to 180; CWRU's 6, 3 and 12 o'clock are 0,
    /// 90 and 180), one configuration each of the outer race faults: a number, or `[low, high]` drawn per record.
    /// Absent: drawn per record within 15 degrees of the centre, on either side.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outer_race_position_deg: Option<Vec<Draw>>,
    /// Relative speed fluctuation per record: the speed is drawn in `rpm (1 +- speed_jitter)`.
    #[serde(default)]
    pub speed_jitter: f64,
    /// Residual unbalance `m_e eps`, kg m.
    #[serde(default = "zero_draw")]
    pub unbalance_kg_m: Draw,
    /// Amplitude of the 2x misalignment force, N.
    #[serde(default = "zero_draw")]
    pub misalignment_force_n: Draw,
    /// Amplitude of the looseness force, N.
    #[serde(default = "zero_draw")]
    pub looseness_force_n: Draw,
    /// Radial clearance, m (negative: interference).
    #[serde(default = "zero_draw")]
    pub radial_clearance_m: Draw,
    /// Cage slip of 1-2 %, redrawn every revolution.
    #[serde(default)]
    pub cage_slip: bool,
    /// Factor on the rig's housing and shaft stiffnesses (moves the resonances: a different machine).
    #[serde(default = "one_draw")]
    pub rig_stiffness_scale: Draw,
    /// Factor on the rig's dampings.
    #[serde(default = "one_draw")]
    pub rig_damping_scale: Draw,
    /// White noise added to every record of the group, dB SNR against the record's RMS.
    pub snr_db: Draw,
    /// RMS of the real healthy part relative to the simulated part (thesis' "real signal ratio").
    #[serde(default = "zero_draw")]
    pub healthy_rms_ratio: Draw,
    /// Records of the real healthy class this group gets (cut from the healthy sources, with the same noise).
    #[serde(default)]
    pub healthy_samples: u32,
    /// Direction the sensor reads, degrees from the load axis: a sensor at angle a reads `x cos a + y sin a` of the
    /// housing's acceleration (0: along the load, as a sensor opposite the load zone reads it).
    #[serde(default = "zero_draw")]
    pub sensor_angle_deg: Draw,
}

fn zero_draw() -> Draw {
    Draw::Fixed(0.0)
}

fn one_draw() -> Draw {
    Draw::Fixed(1.0)
}

/// Sample format of the written signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalFormat {
    /// `.npy` float32: half the disk of float64 and far below the noise floor of any accelerometer.
    #[default]
    NpyF32,
    NpyF64,
}

/// A whole dataset description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSpec {
    pub name: String,
    pub seed: u64,
    pub bearing: BearingSpec,
    #[serde(default)]
    pub rig: RigParams,
    pub contact: ContactLaw,
    pub duration_s: f64,
    pub sample_rate_hz: f64,
    #[serde(default)]
    pub settling_s: Option<f64>,
    pub samples_per_configuration: u32,
    #[serde(default)]
    pub healthy: Vec<HealthySource>,
    pub groups: Vec<GroupSpec>,
    #[serde(default)]
    pub signal_format: SignalFormat,
}

/// Most records one spec may ask for; a larger campaign is several specs or shards of a bigger machine's work.
pub const MAX_RECORDS: u64 = 1_000_000;
/// Largest seed a spec may have: the largest TOML integer (a generated set keeps its spec as TOML).
pub const MAX_SEED: u64 = i64::MAX as u64;

const PRESETS: [(&str, &str); 2] =
    [("thesis-table6", include_str!("presets/thesis-table6.toml")), ("cwru-de", include_str!("presets/cwru-de.toml"))];

impl DatasetSpec {
    /// Parse TOML text; unknown fields and wrong types are errors naming the field and line.
    pub fn from_toml(source: &str, text: &str) -> Result<Self, DatasetError> {
        toml::from_str(text)
            .map_err(|e| DatasetError::Parse { source_name: source.to_string(), message: e.to_string() })
    }

    /// Read a spec file.
    pub fn load(path: &Path) -> Result<(Self, PathBuf), DatasetError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
        let spec = Self::from_toml(&path.display().to_string(), &text)?;
        Ok((spec, path.parent().map(Path::to_path_buf).unwrap_or_default()))
    }

    /// A built-in spec by name.
    pub fn preset(name: &str) -> Result<Self, DatasetError> {
        let (_, text) = PRESETS.iter().find(|(n, _)| *n == name.trim()).ok_or_else(|| DatasetError::UnknownPreset {
            name: name.to_string(),
            known: Self::preset_names().join(", "),
        })?;
        Self::from_toml(&format!("preset {name}"), text)
    }

    pub fn preset_names() -> Vec<&'static str> {
        PRESETS.iter().map(|(n, _)| *n).collect()
    }

    /// The TOML text of the spec (what the output folder keeps a copy of).
    pub fn to_toml(&self) -> Result<String, DatasetError> {
        toml::to_string_pretty(self)
            .map_err(|e| DatasetError::Parse { source_name: self.name.clone(), message: e.to_string() })
    }

    /// Number of records the spec describes.
    pub fn record_count(&self) -> u64 {
        self.groups
            .iter()
            .map(|g| {
                let per_fault = [g.speeds_rpm.len(), g.static_loads_n.len(), g.spans_deg.len(), g.depth_ratios.len()]
                    .iter()
                    .fold(1u64, |acc, &n| acc.saturating_mul(n as u64));
                let positions = g.outer_race_positions().len() as u64;
                let faults = g
                    .faults
                    .iter()
                    .map(|&f| if f == FaultLabel::OuterRace { positions } else { 1 })
                    .fold(0u64, u64::saturating_add);
                faults
                    .saturating_mul(per_fault)
                    .saturating_mul(u64::from(self.samples_per_configuration))
                    .saturating_add(u64::from(g.healthy_samples))
            })
            .fold(0u64, u64::saturating_add)
    }

    /// Everything that can be checked without running a simulation or opening a file; the result is what
    /// [`generate`](super::generate()) takes, so a spec is checked once.
    pub fn check(&self) -> Result<DatasetValidSpec, DatasetError> {
        check_name("name", &self.name)?;
        let bearing = self.bearing.check().map_err(|e| DatasetError::field("bearing", "a bearing", e.to_string()))?;
        positive("duration_s", self.duration_s, 3600.0)?;
        positive("sample_rate_hz", self.sample_rate_hz, SampleRate::MAX_HZ)?;
        let sample_rate = SampleRate::new(self.sample_rate_hz)
            .map_err(|e| DatasetError::field("sample_rate_hz", "a valid sample rate", e.to_string()))?;
        if let Some(s) = self.settling_s {
            if !(s.is_finite() && (0.0..=3600.0).contains(&s)) {
                return Err(DatasetError::field("settling_s", "between 0 and 3600 s", s.to_string()));
            }
        }
        if self.samples_per_configuration == 0 {
            return Err(DatasetError::field("samples_per_configuration", "at least 1", "0".into()));
        }
        if self.seed > MAX_SEED {
            let expected = "at most 9223372036854775807 (the largest TOML integer)";
            return Err(DatasetError::field("seed", expected, self.seed.to_string()));
        }
        for (i, h) in self.healthy.iter().enumerate() {
            h.check(i)?;
        }
        self.check_groups()?;
        let count = self.record_count();
        if count == 0 || count > MAX_RECORDS {
            return Err(DatasetError::field("groups", "between 1 and 1,000,000 records in all", count.to_string()));
        }
        Ok(DatasetValidSpec { spec: self.clone(), bearing, sample_rate })
    }

    fn check_groups(&self) -> Result<(), DatasetError> {
        if self.groups.is_empty() {
            return Err(DatasetError::field("groups", "at least one group", "none".into()));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, g) in self.groups.iter().enumerate() {
            check_name(&format!("groups[{i}].name"), &g.name)?;
            if !names.insert(g.name.as_str()) {
                return Err(DatasetError::field(
                    &format!("groups[{i}].name"),
                    "a name no other group has",
                    g.name.clone(),
                ));
            }
            g.check(&format!("groups[{i}]."), !self.healthy.is_empty())?;
        }
        Ok(())
    }

    /// A Paderborn condition's contact law, when the spec uses Table 3.
    pub fn paderborn_condition(&self) -> Option<PaderbornCondition> {
        match self.contact {
            ContactLaw::PaderbornTable3 { condition } => Some(condition),
            _ => None,
        }
    }
}

/// A spec that passed [`DatasetSpec::check`], with its bearing and sample rate parsed. Read-only: it derefs to the
/// spec it was checked from.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetValidSpec {
    spec: DatasetSpec,
    bearing: BearingGeometry,
    sample_rate: SampleRate,
}

impl DatasetValidSpec {
    pub fn bearing(&self) -> BearingGeometry {
        self.bearing
    }

    pub fn sample_rate(&self) -> SampleRate {
        self.sample_rate
    }
}

impl std::ops::Deref for DatasetValidSpec {
    type Target = DatasetSpec;
    fn deref(&self) -> &DatasetSpec {
        &self.spec
    }
}

impl HealthySource {
    fn check(&self, index: usize) -> Result<(), DatasetError> {
        positive(&format!("healthy[{index}].rpm"), self.rpm, ShaftSpeed::MAX_RPM)?;
        if let Some(rate) = self.sample_rate_hz {
            positive(&format!("healthy[{index}].sample_rate_hz"), rate, SampleRate::MAX_HZ)?;
        }
        if let Some(start_s) = self.start_s {
            if !(start_s.is_finite() && start_s >= 0.0) {
                return Err(DatasetError::field(
                    &format!("healthy[{index}].start_s"),
                    "a time of at least 0 s",
                    start_s.to_string(),
                ));
            }
        }
        if let Some(end_s) = self.end_s {
            let start_s = self.start_s.unwrap_or(0.0);
            if !(end_s.is_finite() && end_s > start_s) {
                return Err(DatasetError::field(
                    &format!("healthy[{index}].end_s"),
                    "a time after start_s (0 s when not given)",
                    format!("{end_s} s, start_s {start_s} s"),
                ));
            }
        }
        Ok(())
    }

    /// The samples of a record of `len` samples at `rate` this source may use: the time range, then its part;
    /// an error when the range passes the record's end or holds no sample.
    pub fn range(&self, index: usize, len: usize, rate: SampleRate) -> Result<std::ops::Range<usize>, DatasetError> {
        let length_s = len as f64 / rate.hz();
        let to_sample = |field: &str, t: f64| {
            let sample = (t * rate.hz()).round();
            if sample > len as f64 {
                return Err(DatasetError::field(
                    &format!("healthy[{index}].{field}"),
                    "within the record",
                    format!("{t} s, but {} is {length_s:.4} s long", self.file.display()),
                ));
            }
            #[allow(clippy::cast_possible_truncation, reason = "a rounded time at least 0 (checked) and at most `len`")]
            Ok(sample as usize)
        };
        let start = self.start_s.map(|t| to_sample("start_s", t)).transpose()?.unwrap_or(0);
        let end = self.end_s.map(|t| to_sample("end_s", t)).transpose()?.unwrap_or(len);
        if end <= start {
            return Err(DatasetError::field(
                &format!("healthy[{index}].end_s"),
                "a time range holding at least one sample",
                format!("{:?} s to {:?} s of a record {length_s:.4} s long", self.start_s, self.end_s),
            ));
        }
        let part = self.part.range(end - start);
        Ok(start + part.start..start + part.end)
    }
}

/// Where outer race spalls are put when a group does not say: within 15 degrees of the load zone's centre, on either
/// side (the signed angle is drawn).
const IN_THE_LOAD_ZONE: Draw = Draw::Uniform([-15.0, 15.0]);

impl GroupSpec {
    /// The outer race spall positions, one configuration each, in degrees from the load zone's centre.
    pub fn outer_race_positions(&self) -> &[Draw] {
        self.outer_race_position_deg.as_deref().unwrap_or(std::slice::from_ref(&IN_THE_LOAD_ZONE))
    }

    /// Everything but the name (checked against the other groups'); `at` is the field prefix, `groups[i].`, and
    /// `has_healthy` whether the spec lists healthy sources.
    fn check(&self, at: &str, has_healthy: bool) -> Result<(), DatasetError> {
        let at = |field: &str| format!("{at}{field}");
        self.check_faults(&at)?;
        for (j, &rpm) in self.speeds_rpm.iter().enumerate() {
            positive(&at(&format!("speeds_rpm[{j}]")), rpm, ShaftSpeed::MAX_RPM)?;
        }
        check_list(&at("static_loads_n"), &self.static_loads_n, |v| (0.0..=1e7).contains(&v), "between 0 and 1e7 N")?;
        check_list(&at("spans_deg"), &self.spans_deg, |v| v > 0.0 && v < 360.0, "in (0, 360) degrees")?;
        check_list(&at("depth_ratios"), &self.depth_ratios, |v| v > 0.0 && v <= 1.0, "in (0, 1]")?;
        if !(self.speed_jitter.is_finite() && (0.0..0.5).contains(&self.speed_jitter)) {
            return Err(DatasetError::field(&at("speed_jitter"), "in [0, 0.5)", self.speed_jitter.to_string()));
        }
        self.check_draws(&at)?;
        self.check_positions(&at)?;
        if (self.healthy_rms_ratio.high() > 0.0 || self.healthy_samples > 0) && !has_healthy {
            return Err(DatasetError::field(
                &at("healthy_rms_ratio"),
                "no mixing and no healthy_samples when the spec lists no healthy sources",
                format!(
                    "healthy_rms_ratio up to {}, healthy_samples {}",
                    self.healthy_rms_ratio.high(),
                    self.healthy_samples
                ),
            ));
        }
        Ok(())
    }

    /// The fault kinds, and the lists every fault configuration needs.
    fn check_faults(&self, at: &dyn Fn(&str) -> String) -> Result<(), DatasetError> {
        if self.faults.contains(&FaultLabel::Healthy) {
            return Err(DatasetError::field(
                &at("faults"),
                "outer_race, inner_race or ball (the healthy class comes from healthy_samples)",
                "healthy".into(),
            ));
        }
        if self.faults.is_empty() {
            if self.healthy_samples == 0 {
                return Err(DatasetError::field(
                    &at("faults"),
                    "at least one fault or some healthy_samples",
                    "none".into(),
                ));
            }
            return Ok(());
        }
        let lists = [
            ("speeds_rpm", self.speeds_rpm.len()),
            ("static_loads_n", self.static_loads_n.len()),
            ("spans_deg", self.spans_deg.len()),
            ("depth_ratios", self.depth_ratios.len()),
        ];
        match lists.iter().find(|(_, len)| *len == 0) {
            Some((field, _)) => Err(DatasetError::field(&at(field), "at least one value", "none".into())),
            None => Ok(()),
        }
    }

    fn check_positions(&self, at: &dyn Fn(&str) -> String) -> Result<(), DatasetError> {
        let Some(positions) = &self.outer_race_position_deg else { return Ok(()) };
        if !self.faults.contains(&FaultLabel::OuterRace) {
            return Err(DatasetError::field(
                &at("outer_race_position_deg"),
                "given only for a group with outer_race faults",
                format!("{} positions for faults {:?}", positions.len(), self.faults),
            ));
        }
        if positions.is_empty() {
            return Err(DatasetError::field(&at("outer_race_position_deg"), "at least one position", "none".into()));
        }
        for (j, position) in positions.iter().enumerate() {
            position.check(&at(&format!("outer_race_position_deg[{j}]")), 0.0, 180.0, "between 0 and 180 degrees")?;
        }
        Ok(())
    }

    fn check_draws(&self, at: &dyn Fn(&str) -> String) -> Result<(), DatasetError> {
        let draws = [
            ("unbalance_kg_m", self.unbalance_kg_m, 0.0, 10.0, "between 0 and 10 kg m"),
            ("misalignment_force_n", self.misalignment_force_n, 0.0, 1e6, "between 0 and 1e6 N"),
            ("looseness_force_n", self.looseness_force_n, 0.0, 1e6, "between 0 and 1e6 N"),
            ("radial_clearance_m", self.radial_clearance_m, -1e-4, 1e-3, "between -1e-4 and 1e-3 m"),
            ("rig_stiffness_scale", self.rig_stiffness_scale, 0.1, 10.0, "between 0.1 and 10"),
            ("rig_damping_scale", self.rig_damping_scale, 0.1, 10.0, "between 0.1 and 10"),
            ("snr_db", self.snr_db, -40.0, 200.0, "between -40 and 200 dB"),
            ("healthy_rms_ratio", self.healthy_rms_ratio, 0.0, 100.0, "between 0 and 100"),
            ("sensor_angle_deg", self.sensor_angle_deg, -180.0, 180.0, "between -180 and 180 degrees"),
        ];
        for (field, draw, lo, hi, expected) in draws {
            draw.check(&at(field), lo, hi, expected)?;
        }
        Ok(())
    }
}

/// Names of specs and groups become folder names: letters, digits, `-`, `_` and `.` only.
fn check_name(field: &str, name: &str) -> Result<(), DatasetError> {
    if name.trim().is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
        return Err(DatasetError::field(field, "letters, digits, '-', '_' or '.'", name.to_string()));
    }
    Ok(())
}

/// Every value of the list `field` is finite and `within` its range.
fn check_list(field: &str, list: &[f64], within: fn(f64) -> bool, expected: &'static str) -> Result<(), DatasetError> {
    match list.iter().enumerate().find(|(_, v)| !(v.is_finite() && within(**v))) {
        Some((j, v)) => Err(DatasetError::field(&format!("{field}[{j}]"), expected, v.to_string())),
        None => Ok(()),
    }
}

fn positive(field: &str, value: f64, high: f64) -> Result<(), DatasetError> {
    if value.is_finite() && value > 0.0 && value <= high {
        Ok(())
    } else {
        Err(DatasetError::field(field, "a finite positive number", value.to_string()))
    }
}
