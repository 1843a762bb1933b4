//! The training-set job: simulate a dataset from a preset or a spec in the job's folder, and optionally train a
//! candidate model on it (installed as `candidate-<job id>`).
//!
//! A spec's real healthy recordings (`healthy[].file`) are relative names inside one folder, the service's
//! `<data_dir>/recordings/`: an absolute path or a `..` is refused with one message that does not depend on
//! whether such a file exists, so the route cannot be used to probe or read the server's files.

use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{JobContext, JobFn};
use crate::dataset::{DatasetError, DatasetSpec, DatasetValidSpec};
use crate::model_store::ModelStore;

/// The kind of job that simulates a training set (and may train a candidate model on it).
pub const TRAINING_SET_JOB: &str = "training_set";

/// The folder of the data folder that healthy recordings are read from.
pub const RECORDINGS_DIR: &str = "recordings";

/// Most Bayesian-optimisation calls a job may ask for.
pub const MAX_CALLS: u32 = 200;

/// The body of `POST /v1/admin/training-sets`, kept as the job's request.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSetRequest {
    /// A built-in spec (`thesis-table6`, `cwru-de`).
    #[serde(default)]
    pub preset: Option<String>,
    /// A spec with the fields of the TOML spec files.
    #[serde(default)]
    pub spec: Option<serde_json::Value>,
    /// Also train a candidate model on the set.
    #[serde(default)]
    pub train: bool,
    /// Make the candidate the default model (only with `train`).
    #[serde(default)]
    pub make_default: bool,
    /// Bayesian-optimisation calls for the candidate.
    #[serde(default)]
    pub calls: Option<u32>,
    /// Override the spec's seed.
    #[serde(default)]
    pub seed: Option<u64>,
}

/// Why a training-set request is refused; [`TrainingSetRequestError::field`] names the field at fault.
#[derive(Debug, thiserror::Error)]
pub enum TrainingSetRequestError {
    #[error("the request does not fit the schema: {message}")]
    Schema { message: String },
    #[error("give exactly one of preset or spec, got {got}")]
    PresetOrSpec { got: &'static str },
    #[error("calls must be between 1 and {MAX_CALLS}, got {calls}")]
    Calls { calls: u32 },
    #[error("make_default is only allowed with train: true")]
    MakeDefaultWithoutTrain,
    #[error(
        "{location} must be a relative name inside the service's recordings folder (SPALL_DATA_DIR/recordings), \
         without '..' or a leading '/'"
    )]
    RecordingOutsideFolder { field: String, location: String },
    #[error("{0}")]
    Spec(#[source] DatasetError),
}

impl TrainingSetRequestError {
    /// The field at fault, as a path into the request body.
    pub fn field(&self) -> String {
        match self {
            TrainingSetRequestError::Schema { .. } => "body".into(),
            TrainingSetRequestError::PresetOrSpec { .. } => "preset".into(),
            TrainingSetRequestError::Calls { .. } => "calls".into(),
            TrainingSetRequestError::MakeDefaultWithoutTrain => "make_default".into(),
            TrainingSetRequestError::RecordingOutsideFolder { field, .. } => field.clone(),
            TrainingSetRequestError::Spec(DatasetError::Field { field, .. }) => format!("spec.{field}"),
            TrainingSetRequestError::Spec(DatasetError::UnknownPreset { .. }) => "preset".into(),
            TrainingSetRequestError::Spec(_) => "spec".into(),
        }
    }
}

/// A request whose spec was checked: what a job runs.
#[derive(Debug, Clone)]
pub struct CheckedTrainingSet {
    pub request: TrainingSetRequest,
    pub spec: DatasetValidSpec,
}

impl TrainingSetRequest {
    /// Parse a request body's JSON value.
    pub fn from_json(value: serde_json::Value) -> Result<Self, TrainingSetRequestError> {
        serde_json::from_value(value).map_err(|e| TrainingSetRequestError::Schema { message: e.to_string() })
    }

    /// The request's own fields first, then the spec it names, checked.
    pub fn check(self) -> Result<CheckedTrainingSet, TrainingSetRequestError> {
        if let Some(calls) = self.calls.filter(|c| !(1..=MAX_CALLS).contains(c)) {
            return Err(TrainingSetRequestError::Calls { calls });
        }
        if self.make_default && !self.train {
            return Err(TrainingSetRequestError::MakeDefaultWithoutTrain);
        }
        let mut spec = match (&self.preset, &self.spec) {
            (Some(name), None) => DatasetSpec::preset(name).map_err(TrainingSetRequestError::Spec)?,
            (None, Some(value)) => serde_json::from_value(value.clone()).map_err(|e| {
                TrainingSetRequestError::Spec(DatasetError::Parse {
                    source_name: "spec".into(),
                    message: e.to_string(),
                })
            })?,
            (Some(_), Some(_)) => return Err(TrainingSetRequestError::PresetOrSpec { got: "both" }),
            (None, None) => return Err(TrainingSetRequestError::PresetOrSpec { got: "neither" }),
        };
        if let Some(seed) = self.seed {
            spec.seed = seed;
        }
        for (index, source) in spec.healthy.iter().enumerate() {
            if !is_plain_relative(&source.file) {
                let (field, location) = match &self.preset {
                    Some(name) => ("preset".to_string(), format!("healthy[{index}].file of preset '{name}'")),
                    None => (format!("spec.healthy[{index}].file"), format!("spec.healthy[{index}].file")),
                };
                return Err(TrainingSetRequestError::RecordingOutsideFolder { field, location });
            }
        }
        let spec = spec.check().map_err(TrainingSetRequestError::Spec)?;
        Ok(CheckedTrainingSet { request: self, spec })
    }
}

/// Only names that go down from a folder: no root, no drive, no `..`, no `.`.
fn is_plain_relative(path: &Path) -> bool {
    !path.as_os_str().is_empty() && path.components().all(|c| matches!(c, Component::Normal(_)))
}

/// The work of a training-set job: generate the set in the job's folder from healthy recordings in
/// `recordings_dir`, then (when asked) train a candidate model on it and install it in `models`.
pub fn work(models: Arc<ModelStore>, recordings_dir: PathBuf) -> JobFn {
    Arc::new(move |request: &serde_json::Value, ctx: &JobContext| {
        let checked = TrainingSetRequest::from_json(request.clone())?.check()?;
        let out_dir = ctx.work_dir.join("dataset");
        let relative = ctx.work_dir_relative.join("dataset");
        let options = crate::dataset::GenerateOptions {
            base_dir: recordings_dir.clone(),
            out_dir: out_dir.clone(),
            shard: crate::dataset::Shard::WHOLE,
            threads: 0,
        };
        let cancel = ctx.cancel_flag();
        let progress = |done, total| ctx.progress("simulating", done, total);
        let mut summary = crate::dataset::generate(&checked.spec, &options, &progress, &cancel)?;
        summary.manifest = relative.join("manifest.csv").display().to_string();
        let mut result = serde_json::json!({
            "dataset": relative.display().to_string(),
            "manifest": summary.manifest,
            "summary": summary,
        });
        if checked.request.train {
            let (id, cross_validation) = train_candidate(&models, &checked, &out_dir, ctx)?;
            result["candidate_model_id"] = serde_json::Value::String(id);
            result["cross_validation"] = cross_validation;
        }
        Ok(result)
    })
}

fn train_candidate(
    models: &ModelStore,
    checked: &CheckedTrainingSet,
    out_dir: &Path,
    ctx: &JobContext,
) -> anyhow::Result<(String, serde_json::Value)> {
    let spec = &checked.spec;
    let calls = checked.request.calls.unwrap_or(20) as usize;
    ctx.progress("training", 0, calls as u64);
    let options = crate::training::run::TrainOptions {
        calls,
        seed: spec.seed,
        window_s: spec.duration_s.min(1.0),
        bearing: Some(spec.bearing()),
        rig: format!("simulated set '{}' (job {})", spec.name, ctx.id),
        ..crate::training::run::TrainOptions::for_simulated_faults()
    };
    let trained = crate::training::run::train_from_manifests(
        &[out_dir.join("manifest.csv")],
        &options.check()?,
        &|done, total| ctx.progress("training", done as u64, total as u64),
        &ctx.cancel_flag(),
    )?;
    let id = format!("candidate-{}", ctx.id);
    let (model, _) = models.install(&id, &trained.to_bytes()?, checked.request.make_default)?;
    Ok((id, serde_json::to_value(&model.metadata.cross_validation)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(value: serde_json::Value) -> Result<CheckedTrainingSet, TrainingSetRequestError> {
        TrainingSetRequest::from_json(value)?.check()
    }

    #[test]
    fn the_request_fields_are_named_as_sent() {
        let err = request(serde_json::json!({"preset": "cwru-de", "calls": 0})).unwrap_err();
        assert_eq!(err.field(), "calls", "{err}");
        let err = request(serde_json::json!({"preset": "thesis-table6", "make_default": true})).unwrap_err();
        assert_eq!(err.field(), "make_default", "{err}");
        assert_eq!(request(serde_json::json!({})).unwrap_err().field(), "preset");
        assert_eq!(request(serde_json::json!({"preset": "nope"})).unwrap_err().field(), "preset");
        assert_eq!(request(serde_json::json!({"train": "yes"})).unwrap_err().field(), "body");
    }

    #[test]
    fn only_plain_relative_names_are_recordings() {
        for good in ["a.mat", "machine-7/healthy.wav"] {
            assert!(is_plain_relative(Path::new(good)), "{good}");
        }
        for bad in ["", "/etc/passwd", "../x.mat", "a/../../x.mat", "./a.mat", "/nonexistent"] {
            assert!(!is_plain_relative(Path::new(bad)), "{bad}");
        }
    }
}
