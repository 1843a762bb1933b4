//! The settings of a commissioning run: [`CommissionParams`] -> [`CommissionParams::check`] ->
//! [`CommissionValidParams`].

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::CommissionError;

/// Most calls of the Bayesian search one run may ask for.
pub const MAX_CALLS: usize = 500;
/// Most members of an ensemble one run may ask for.
pub const MAX_MEMBERS: usize = 16;

/// Unchecked settings of [`super::run`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommissionParams {
    /// Seed of the simulated set and of the search.
    pub seed: u64,
    /// Calls of the Bayesian search of the encoder's and SVM's parameters.
    pub calls: usize,
    /// Worker threads for generation and training; 0 = the rayon pool the call is made from.
    pub threads: usize,
    /// Members of the model: one per draw of the simulated set (each with its own seed), each searched and
    /// fitted on its own draw ([`crate::training::ensemble`]); 1 for a single model.
    pub members: usize,
    /// Length of one analysis window, seconds.
    pub window_s: f64,
    /// Simulated records per configuration of the planned set.
    pub samples_per_configuration: u32,
    /// Folder for the generated set; `None` = a temporary folder removed after the run.
    pub work_dir: Option<PathBuf>,
    /// An expert's dataset spec in place of the one planned from the machine; its healthy sources are replaced by
    /// the healthy recordings' training parts, everything else (rate included) is used as written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec: Option<crate::dataset::DatasetSpec>,
}

impl Default for CommissionParams {
    /// The recipe of the shipped model (`models/train_default.sh`): three members, 20 calls each, seed 0, 1 s
    /// windows, two simulated records per configuration. Three members because a model trained on simulated faults
    /// depends on its draw of the simulated set: one draw's window accuracy swung 13.4 points over five seeds on
    /// CWRU protocol 3 (simulated faults and the real healthy record, the commissioning case), a three-member
    /// ensemble's 0.8 (`docs/results.md`).
    fn default() -> Self {
        Self {
            seed: 0,
            calls: 20,
            threads: 0,
            members: 3,
            window_s: 1.0,
            samples_per_configuration: 2,
            work_dir: None,
            spec: None,
        }
    }
}

impl CommissionParams {
    pub fn check(self) -> Result<CommissionValidParams, CommissionError> {
        let field = |field: &'static str, message: String| CommissionError::Param { field, message };
        if !(2..=MAX_CALLS).contains(&self.calls) {
            return Err(field("calls", format!("must be 2-{MAX_CALLS}, got {}", self.calls)));
        }
        if self.seed > crate::dataset::MAX_SEED {
            return Err(field("seed", format!("must be at most {}, got {}", crate::dataset::MAX_SEED, self.seed)));
        }
        if !(1..=MAX_MEMBERS).contains(&self.members) {
            return Err(field("members", format!("must be 1-{MAX_MEMBERS}, got {}", self.members)));
        }
        if !(self.window_s.is_finite() && (0.05..=60.0).contains(&self.window_s)) {
            return Err(field("window_s", format!("must be 0.05-60 s, got {}", self.window_s)));
        }
        if !(1..=16).contains(&self.samples_per_configuration) {
            return Err(field(
                "samples_per_configuration",
                format!("must be 1-16, got {}", self.samples_per_configuration),
            ));
        }
        if let Some(spec) = &self.spec {
            spec.check().map_err(|e| field("spec", e.to_string()))?;
        }
        if self.threads > 1024 {
            return Err(field("threads", format!("must be at most 1024, got {}", self.threads)));
        }
        Ok(CommissionValidParams { params: self })
    }
}

/// Checked settings of [`super::run`]; read-only, it derefs to the settings it was checked from.
#[derive(Debug, Clone, PartialEq)]
pub struct CommissionValidParams {
    params: CommissionParams,
}

impl std::ops::Deref for CommissionValidParams {
    type Target = CommissionParams;
    fn deref(&self) -> &CommissionParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_settings_name_their_field() {
        let cases = [
            (CommissionParams { calls: 1, ..Default::default() }, "calls"),
            (CommissionParams { members: 0, ..Default::default() }, "members"),
            (CommissionParams { seed: u64::MAX, ..Default::default() }, "seed"),
            (CommissionParams { members: MAX_MEMBERS + 1, ..Default::default() }, "members"),
            (CommissionParams { window_s: 0.0, ..Default::default() }, "window_s"),
            (CommissionParams { window_s: f64::NAN, ..Default::default() }, "window_s"),
            (CommissionParams { samples_per_configuration: 0, ..Default::default() }, "samples_per_configuration"),
        ];
        for (params, field) in cases {
            match params.check() {
                Err(CommissionError::Param { field: got, .. }) => assert_eq!(got, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        let default = CommissionParams::default().check().unwrap();
        assert_eq!((default.calls, default.members), (20, 3));
    }
}
