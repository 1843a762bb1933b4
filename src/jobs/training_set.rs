//! The training-set job: simulate a dataset from a preset or a spec in the job's folder, and optionally train a
//! candidate model on it (installed as `candidate-<job id>`).
//!
//! A spec's real healthy recordings (`healthy[].file`) name recordings uploaded to a machine, as
//! `"<machine id>/<recording name>"` (`PUT /v1/admin/machines/{id}/recordings/{name}`); the request never names a
//! server path. Any other form - an absolute path, a `..`, a file name under the data folder - is refused with one
//! message that does not depend on whether such a file exists, so the route cannot be used to probe or read the
//! server's files. A recording's channel, rate and time range fill the source's fields the spec leaves out.
use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{JobContext, JobFn};
use crate::dataset::{DatasetError, DatasetSpec, DatasetValidSpec};
use crate::machine::MachineId;
use crate::machine_store::{MachineStore, RecordingName};
use crate::model_store::ModelStore;

/// The kind of job that simulates a training set (and may train a candidate model on it).
pub const TRAINING_SET_JOB: &str = "training_set";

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
        "{location} must name a recording uploaded to a machine, as '<machine id>/<recording name>' (PUT \
         /v1/admin/machines/{{id}}/recordings/{{name}}); paths on the server, including names under \
         SPALL_DATA_DIR/recordings, are not read"
    )]
    NotAMachineRecording { field: String, location: String },
    #[error("{location}: machine '{machine}' has no recording '{name}'")]
    UnknownRecording { field: String, location: String, machine: String, name: String },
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
            TrainingSetRequestError::NotAMachineRecording { field, .. }
            | TrainingSetRequestError::UnknownRecording { field, .. } => field.clone(),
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

    /// The request's own fields first, then the spec it names, its healthy sources resolved to the machine
    /// recordings they name (relative to `machines`' folder), checked.
    pub fn check(self, machines: &MachineStore) -> Result<CheckedTrainingSet, TrainingSetRequestError> {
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
        for (index, source) in spec.healthy.iter_mut().enumerate() {
            let (field, location) = match &self.preset {
                Some(name) => ("preset".to_string(), format!("healthy[{index}].file of preset '{name}'")),
                None => (format!("spec.healthy[{index}].file"), format!("spec.healthy[{index}].file")),
            };
            resolve_recording(machines, source, field, location)?;
        }
        let spec = spec.check().map_err(TrainingSetRequestError::Spec)?;
        Ok(CheckedTrainingSet { request: self, spec })
    }
}

/// `"<machine>/<recording>"` with both names valid, or `None`.
fn machine_recording(file: &Path) -> Option<(MachineId, RecordingName)> {
    let text = file.to_str()?;
    let (machine, name) = text.split_once('/')?;
    Some((MachineId::new(machine).ok()?, RecordingName::new(name).ok()?))
}

/// Point `source` at the machine recording it names (relative to the machines folder) and fill in what the
/// recording knows and the source leaves out.
fn resolve_recording(
    machines: &MachineStore,
    source: &mut crate::dataset::HealthySource,
    field: String,
    location: String,
) -> Result<(), TrainingSetRequestError> {
    let Some((machine, name)) = machine_recording(&source.file) else {
        return Err(TrainingSetRequestError::NotAMachineRecording { field, location });
    };
    let info = machines.recording(&machine, &name).map_err(|_| TrainingSetRequestError::UnknownRecording {
        field,
        location,
        machine: machine.to_string(),
        name: name.to_string(),
    })?;
    source.file = machines.recording_relative_path(&machine, &info);
    source.channel = source.channel.take().or(Some(info.channel.clone()));
    source.sample_rate_hz = source.sample_rate_hz.or(Some(info.sample_rate_hz));
    if source.start_s.is_none() && source.end_s.is_none() {
        (source.start_s, source.end_s) = (Some(info.start_s), Some(info.end_s));
    }
    Ok(())
}

/// The work of a training-set job: generate the set in the job's folder from machine recordings, then (when
/// asked) train a candidate model on it and install it in `models`.
pub fn work(models: Arc<ModelStore>, machines: Arc<MachineStore>) -> JobFn {
    Arc::new(move |request: &serde_json::Value, ctx: &JobContext| {
        let checked = TrainingSetRequest::from_json(request.clone())?.check(&machines)?;
        let out_dir = ctx.work_dir.join("dataset");
        let relative = ctx.work_dir_relative.join("dataset");
        let options = crate::dataset::GenerateOptions {
            base_dir: machines.root().to_path_buf(),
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
        let dir = tempfile::tempdir().unwrap();
        let store = MachineStore::open(dir.path(), crate::machine_store::Quotas { per_machine: 1, total: 1 }).unwrap();
        TrainingSetRequest::from_json(value)?.check(&store)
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
        // The preset's healthy record is a file name, which no longer names anything the service reads.
        let err = request(serde_json::json!({"preset": "cwru-de"})).unwrap_err();
        assert!(matches!(err, TrainingSetRequestError::NotAMachineRecording { .. }), "{err}");
    }

    #[test]
    fn only_machine_recording_names_are_recordings() {
        assert!(machine_recording(Path::new("pump-7/first-half")).is_some());
        for bad in ["", "/etc/passwd", "../x.mat", "a/../../x.mat", "./a.mat", "pump-7/x.mat", "a/b/c", "normal.mat"] {
            assert!(machine_recording(Path::new(bad)).is_none(), "{bad}");
        }
    }
}
