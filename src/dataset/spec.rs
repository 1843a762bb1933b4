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

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bearing::{BearingGeometry, BearingGeometryFields};
use crate::domain::FaultLabel;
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

/// A bearing by preset name or by its numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BearingSpec {
    Preset(String),
    Geometry(BearingGeometryFields),
}

impl BearingSpec {
    pub fn resolve(&self) -> Result<BearingGeometry, DatasetError> {
        match self {
            BearingSpec::Preset(name) => BearingGeometry::preset(name),
            BearingSpec::Geometry(fields) => BearingGeometry::try_from(*fields),
        }
        .map_err(|e| DatasetError::field("bearing", "a preset name or a valid geometry", e.to_string()))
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
    #[serde(default)]
    pub part: RecordPart,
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
                let configs = [
                    g.faults.len(),
                    g.speeds_rpm.len(),
                    g.static_loads_n.len(),
                    g.spans_deg.len(),
                    g.depth_ratios.len(),
                ]
                .iter()
                .fold(1u64, |acc, &n| acc.saturating_mul(n as u64));
                configs
                    .saturating_mul(u64::from(self.samples_per_configuration))
                    .saturating_add(u64::from(g.healthy_samples))
            })
            .fold(0u64, u64::saturating_add)
    }

    /// Everything that can be checked without running a simulation or opening a file.
    pub fn check(&self) -> Result<(), DatasetError> {
        if self.name.trim().is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(DatasetError::field("name", "letters, digits, '-', '_' or '.'", self.name.clone()));
        }
        self.bearing.resolve()?;
        let positive = |field: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(DatasetError::field(field, "a finite positive number", v.to_string()))
            }
        };
        positive("duration_s", self.duration_s, 3600.0)?;
        positive("sample_rate_hz", self.sample_rate_hz, 10e6)?;
        if let Some(s) = self.settling_s {
            if !(s.is_finite() && (0.0..=3600.0).contains(&s)) {
                return Err(DatasetError::field("settling_s", "between 0 and 3600 s", s.to_string()));
            }
        }
        if self.samples_per_configuration == 0 {
            return Err(DatasetError::field("samples_per_configuration", "at least 1", "0".into()));
        }
        for (i, h) in self.healthy.iter().enumerate() {
            positive(&format!("healthy[{i}].rpm"), h.rpm, 600_000.0)?;
            if let Some(rate) = h.sample_rate_hz {
                positive(&format!("healthy[{i}].sample_rate_hz"), rate, 10e6)?;
            }
        }
        if self.groups.is_empty() {
            return Err(DatasetError::field("groups", "at least one group", "none".into()));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, g) in self.groups.iter().enumerate() {
            let at = |field: &str| format!("groups[{i}].{field}");
            if g.name.trim().is_empty() || !g.name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
                return Err(DatasetError::field(&at("name"), "letters, digits, '-', '_' or '.'", g.name.clone()));
            }
            if !names.insert(g.name.clone()) {
                return Err(DatasetError::field(&at("name"), "a name no other group has", g.name.clone()));
            }
            if g.faults.contains(&FaultLabel::Healthy) {
                return Err(DatasetError::field(
                    &at("faults"),
                    "outer_race, inner_race or ball (the healthy class comes from healthy_samples)",
                    "healthy".into(),
                ));
            }
            let has_faults = !g.faults.is_empty();
            if !has_faults && g.healthy_samples == 0 {
                return Err(DatasetError::field(
                    &at("faults"),
                    "at least one fault or some healthy_samples",
                    "none".into(),
                ));
            }
            if has_faults {
                for (field, list) in [("speeds_rpm", &g.speeds_rpm), ("static_loads_n", &g.static_loads_n)] {
                    if list.is_empty() {
                        return Err(DatasetError::field(&at(field), "at least one value", "none".into()));
                    }
                }
                for (field, list) in [("spans_deg", &g.spans_deg), ("depth_ratios", &g.depth_ratios)] {
                    if list.is_empty() {
                        return Err(DatasetError::field(&at(field), "at least one value", "none".into()));
                    }
                }
            }
            for (j, &rpm) in g.speeds_rpm.iter().enumerate() {
                positive(&at(&format!("speeds_rpm[{j}]")), rpm, 600_000.0)?;
            }
            for (j, &load) in g.static_loads_n.iter().enumerate() {
                if !(load.is_finite() && (0.0..=1e7).contains(&load)) {
                    return Err(DatasetError::field(
                        &at(&format!("static_loads_n[{j}]")),
                        "between 0 and 1e7 N",
                        load.to_string(),
                    ));
                }
            }
            for (j, &span) in g.spans_deg.iter().enumerate() {
                if !(span.is_finite() && span > 0.0 && span < 360.0) {
                    return Err(DatasetError::field(
                        &at(&format!("spans_deg[{j}]")),
                        "in (0, 360) degrees",
                        span.to_string(),
                    ));
                }
            }
            for (j, &ratio) in g.depth_ratios.iter().enumerate() {
                if !(ratio.is_finite() && ratio > 0.0 && ratio <= 1.0) {
                    return Err(DatasetError::field(
                        &at(&format!("depth_ratios[{j}]")),
                        "in (0, 1]",
                        ratio.to_string(),
                    ));
                }
            }
            if !(g.speed_jitter.is_finite() && (0.0..0.5).contains(&g.speed_jitter)) {
                return Err(DatasetError::field(&at("speed_jitter"), "in [0, 0.5)", g.speed_jitter.to_string()));
            }
            g.unbalance_kg_m.check(&at("unbalance_kg_m"), 0.0, 10.0, "between 0 and 10 kg m")?;
            g.misalignment_force_n.check(&at("misalignment_force_n"), 0.0, 1e6, "between 0 and 1e6 N")?;
            g.looseness_force_n.check(&at("looseness_force_n"), 0.0, 1e6, "between 0 and 1e6 N")?;
            g.radial_clearance_m.check(&at("radial_clearance_m"), -1e-4, 1e-3, "between -1e-4 and 1e-3 m")?;
            g.rig_stiffness_scale.check(&at("rig_stiffness_scale"), 0.1, 10.0, "between 0.1 and 10")?;
            g.rig_damping_scale.check(&at("rig_damping_scale"), 0.1, 10.0, "between 0.1 and 10")?;
            g.snr_db.check(&at("snr_db"), -40.0, 200.0, "between -40 and 200 dB")?;
            g.healthy_rms_ratio.check(&at("healthy_rms_ratio"), 0.0, 100.0, "between 0 and 100")?;
            if (g.healthy_rms_ratio.high() > 0.0 || g.healthy_samples > 0) && self.healthy.is_empty() {
                return Err(DatasetError::field(
                    &at("healthy_rms_ratio"),
                    "no mixing and no healthy_samples when the spec lists no healthy sources",
                    format!(
                        "healthy_rms_ratio up to {}, healthy_samples {}",
                        g.healthy_rms_ratio.high(),
                        g.healthy_samples
                    ),
                ));
            }
        }
        let count = self.record_count();
        if count == 0 || count > MAX_RECORDS {
            return Err(DatasetError::field("groups", "between 1 and 1,000,000 records in all", count.to_string()));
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
