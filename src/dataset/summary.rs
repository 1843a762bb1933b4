//! `summary.json`: what a run (or a merge of shards) made, counted from its manifest.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{DatasetSpec, Shard};
use crate::domain::FaultLabel;
use crate::formats::manifest::Manifest;

/// What a run made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetSummary {
    pub name: String,
    pub seed: u64,
    pub shard: Shard,
    pub records: u64,
    pub records_in_spec: u64,
    pub per_label: BTreeMap<FaultLabel, u64>,
    pub per_group: BTreeMap<String, u64>,
    pub per_group_and_label: BTreeMap<String, BTreeMap<FaultLabel, u64>>,
    pub sample_rate_hz: f64,
    pub duration_s: f64,
    pub manifest: String,
    pub spall_version: String,
    pub threads: usize,
    pub wall_time_s: f64,
    /// Simulated fault records whose bearing carries no ball at rest (radial clearance above the static
    /// deflection): their spall has no load zone to be felt in, so they bear a fault label without fault evidence.
    /// Non-zero is worth a look: less clearance, more load, or `static_load_path = "through_bearing"` on the rig.
    #[serde(default)]
    pub fault_records_without_loaded_balls: u64,
}

impl DatasetSummary {
    /// Count the rows of `manifest`, a run of `spec` (or of its `shard`).
    pub(crate) fn of_manifest(
        spec: &DatasetSpec,
        shard: Shard,
        manifest: &Manifest,
        threads: usize,
        wall_time_s: f64,
    ) -> Self {
        let mut per_label = BTreeMap::new();
        let mut per_group = BTreeMap::new();
        let mut per_group_and_label: BTreeMap<String, BTreeMap<FaultLabel, u64>> = BTreeMap::new();
        for e in &manifest.entries {
            *per_label.entry(e.label).or_insert(0) += 1;
            *per_group.entry(e.group.clone()).or_insert(0) += 1;
            *per_group_and_label.entry(e.group.clone()).or_default().entry(e.label).or_insert(0) += 1;
        }
        DatasetSummary {
            name: spec.name.clone(),
            seed: spec.seed,
            shard,
            records: manifest.entries.len() as u64,
            records_in_spec: spec.record_count(),
            per_label,
            per_group,
            per_group_and_label,
            sample_rate_hz: spec.sample_rate_hz,
            duration_s: spec.duration_s,
            manifest: manifest.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            spall_version: env!("CARGO_PKG_VERSION").to_string(),
            threads,
            wall_time_s,
            fault_records_without_loaded_balls: 0,
        }
    }

    /// Simulated fault records (every label but healthy).
    pub fn fault_records(&self) -> u64 {
        self.per_label.iter().filter(|(label, _)| **label != FaultLabel::Healthy).map(|(_, n)| n).sum()
    }
}
