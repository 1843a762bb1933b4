//! The commission job: from a machine's description and its uploaded healthy recordings to a candidate model and
//! its validation report, installed as `commission-<job id>` and recorded as the machine's candidate (not its
//! default until promoted).
//!
//! The job runs [`crate::commission::run`], what `spall commission` runs: the simulated set planned from the
//! machine, each uploaded recording split in time into a training and a validation part, the recipe for simulated
//! faults trained, the machine's healthy baseline fitted, and the candidate validated; its answer is the validation
//! report with the recordings used. At submission the request is checked against the machine store, and the
//! simulated set a simpler plan derives from the machine (the `cwru-de` design with the machine's bearing, speeds,
//! classes and load) must pass the dataset spec's checks, so a machine that cannot be simulated is a 422, not a
//! failed job.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{JobContext, JobFn};
use crate::dataset::{DatasetError, DatasetSpec, HealthySource, RecordPart};
use crate::domain::FaultLabel;
use crate::machine::{Machine, MachineId, OperatingSpeeds};
use crate::machine_store::{MachineStore, RecordingInfo, COMMISSION_WINDOW_S as WINDOW_S};
use crate::model_store::ModelStore;

/// The kind of job that commissions a machine.
pub const COMMISSION_JOB: &str = "commission";
/// Most Bayesian-optimisation calls a commission may ask for.
pub const MAX_CALLS: u32 = 200;
/// Calls when the request gives none.
pub const DEFAULT_CALLS: u32 = 20;
/// Most worker threads a request may ask for.
pub const MAX_THREADS: usize = 256;
/// Highest analysis rate of the simulated set: the encoder's orders and the demodulation band of a ball bearing at
/// industrial speeds sit well below 6 kHz.
pub const MAX_ANALYSIS_RATE_HZ: f64 = 12_000.0;
/// Most operating speeds simulated; a longer list is thinned evenly (its lowest and highest always kept).
pub const MAX_SIMULATED_SPEEDS: usize = 8;

/// The body of `POST /v1/admin/machines/{id}/commission`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommissionBody {
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub calls: Option<u32>,
    /// Members of the model, one per draw of the simulated set (absent: [`crate::commission::CommissionParams`]'s
    /// default).
    #[serde(default)]
    pub members: Option<usize>,
    /// Threads of the simulation (0 or absent: the job pool).
    #[serde(default)]
    pub threads: Option<usize>,
}

/// A commission job's request as kept in its record: the machine and the body.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommissionRequest {
    pub machine: MachineId,
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub calls: Option<u32>,
    #[serde(default)]
    pub members: Option<usize>,
    #[serde(default)]
    pub threads: Option<usize>,
}

impl CommissionRequest {
    /// The request for `machine` with a body's fields.
    pub fn new(machine: MachineId, body: CommissionBody) -> Self {
        Self { machine, seed: body.seed, calls: body.calls, members: body.members, threads: body.threads }
    }
}

/// Why a commission request is refused; [`CommissionRequestError::field`] names the field at fault.
#[derive(Debug, thiserror::Error)]
pub enum CommissionRequestError {
    #[error("the request does not fit the schema: {message}")]
    Schema { message: String },
    #[error("calls must be between 1 and {MAX_CALLS}, got {calls}")]
    Calls { calls: u32 },
    #[error("threads must be between 0 and {MAX_THREADS}, got {threads}")]
    Threads { threads: usize },
    #[error("members must be between 1 and {max}, got {members}", max = crate::commission::MAX_MEMBERS)]
    Members { members: usize },
    #[error("no machine with id '{machine}'")]
    UnknownMachine { machine: String },
    #[error(
        "machine '{machine}' has no recordings: upload a healthy one first (PUT /v1/admin/machines/{machine}/recordings/{{name}})"
    )]
    NoRecordings { machine: String },
    #[error("the simulated set derived from the machine is refused: {0}")]
    Spec(#[source] DatasetError),
}

impl CommissionRequestError {
    pub fn field(&self) -> &'static str {
        match self {
            CommissionRequestError::Schema { .. } => "body",
            CommissionRequestError::Calls { .. } => "calls",
            CommissionRequestError::Threads { .. } => "threads",
            CommissionRequestError::Members { .. } => "members",
            CommissionRequestError::UnknownMachine { .. } => "id",
            CommissionRequestError::NoRecordings { .. } => "recordings",
            CommissionRequestError::Spec(_) => "machine",
        }
    }
}

/// A request checked against the machine store: what a job runs.
#[derive(Debug, Clone)]
pub struct CheckedCommission {
    pub request: CommissionRequest,
    pub machine: Machine,
    pub recordings: Vec<RecordingInfo>,
    pub spec: crate::dataset::DatasetValidSpec,
}

impl CommissionRequest {
    pub fn from_json(value: serde_json::Value) -> Result<Self, CommissionRequestError> {
        serde_json::from_value(value).map_err(|e| CommissionRequestError::Schema { message: e.to_string() })
    }

    pub fn check(self, machines: &MachineStore) -> Result<CheckedCommission, CommissionRequestError> {
        if let Some(calls) = self.calls.filter(|c| !(1..=MAX_CALLS).contains(c)) {
            return Err(CommissionRequestError::Calls { calls });
        }
        if let Some(threads) = self.threads.filter(|t| *t > MAX_THREADS) {
            return Err(CommissionRequestError::Threads { threads });
        }
        if let Some(members) = self.members.filter(|m| !(1..=crate::commission::MAX_MEMBERS).contains(m)) {
            return Err(CommissionRequestError::Members { members });
        }
        let unknown = || CommissionRequestError::UnknownMachine { machine: self.machine.to_string() };
        let machine = machines.machine(&self.machine).map_err(|_| unknown())?;
        let recordings = machines.recordings(&self.machine).map_err(|_| unknown())?;
        if recordings.is_empty() {
            return Err(CommissionRequestError::NoRecordings { machine: self.machine.to_string() });
        }
        let spec = commission_spec(&machine, machines, &recordings, self.seed)?;
        Ok(CheckedCommission { request: self, machine, recordings, spec })
    }
}

/// The speeds simulated: the listed ones (thinned to [`MAX_SIMULATED_SPEEDS`]), or a range's ends and middle.
fn simulated_speeds(speeds: &OperatingSpeeds) -> Vec<f64> {
    match speeds {
        OperatingSpeeds::Listed(list) if list.len() <= MAX_SIMULATED_SPEEDS => list.iter().map(|s| s.rpm()).collect(),
        OperatingSpeeds::Listed(list) => {
            let last = list.len() - 1;
            let mut picked: Vec<f64> =
                (0..MAX_SIMULATED_SPEEDS).map(|i| list[i * last / (MAX_SIMULATED_SPEEDS - 1)].rpm()).collect();
            picked.dedup();
            picked
        }
        OperatingSpeeds::Range { low, high } => {
            let mut picked = vec![low.rpm(), (low.rpm() + high.rpm()) / 2.0, high.rpm()];
            picked.dedup();
            picked
        }
    }
}

/// The simulated set for a machine (see the module docs), its healthy sources relative to the machines folder.
fn commission_spec(
    machine: &Machine,
    machines: &MachineStore,
    recordings: &[RecordingInfo],
    seed: Option<u64>,
) -> Result<crate::dataset::DatasetValidSpec, CommissionRequestError> {
    let mut spec = DatasetSpec::preset("cwru-de").map_err(CommissionRequestError::Spec)?;
    spec.name = format!("commission-{}", machine.id());
    spec.seed = seed.unwrap_or(spec.seed);
    spec.bearing = machine.params().bearing.clone();
    spec.sample_rate_hz = machine.sample_rate().hz().min(MAX_ANALYSIS_RATE_HZ);
    spec.healthy = recordings
        .iter()
        .map(|info| HealthySource {
            file: machines.recording_relative_path(machine.id(), info),
            channel: Some(info.channel.clone()),
            sample_rate_hz: Some(info.sample_rate_hz),
            rpm: info.rpm,
            part: RecordPart::All,
            start_s: Some(info.start_s),
            end_s: Some(info.end_s),
        })
        .collect();
    let speeds = simulated_speeds(machine.speeds());
    let faults: Vec<FaultLabel> = machine.classes().iter().copied().filter(|c| *c != FaultLabel::Healthy).collect();
    let loads = machine.params().static_load_n;
    for (index, group) in spec.groups.iter_mut().enumerate() {
        group.speeds_rpm.clone_from(&speeds);
        group.faults.clone_from(&faults);
        if let Some([low, high]) = loads {
            group.static_loads_n = vec![if index == 0 { low } else { high }];
        }
    }
    spec.check().map_err(CommissionRequestError::Spec)
}

/// What the job answers: the candidate's id, the recordings used and the validation report
/// ([`crate::commission::CommissionReport`], the same as `spall commission --report` and the model's metadata).
#[derive(Debug, Serialize)]
struct JobAnswer {
    machine: String,
    candidate_model_id: String,
    recordings: Vec<RecordingUsed>,
    report: crate::commission::CommissionReport,
}

#[derive(Debug, Serialize)]
struct RecordingUsed {
    name: String,
    sha256: String,
    rpm: f64,
    sample_rate_hz: f64,
    duration_s: f64,
}

/// The work of a commission job: [`crate::commission::run`] on the machine's uploaded recordings, the candidate
/// installed (not as a default) and recorded as the machine's.
pub fn work(models: Arc<ModelStore>, machines: Arc<MachineStore>) -> JobFn {
    Arc::new(move |request: &serde_json::Value, ctx: &JobContext| {
        let checked = CommissionRequest::from_json(request.clone())?.check(&machines)?;
        let healthy = healthy_recordings(&machines, &checked);
        let defaults = crate::commission::CommissionParams::default();
        let params = crate::commission::CommissionParams {
            seed: checked.spec.seed,
            calls: checked.request.calls.unwrap_or(DEFAULT_CALLS) as usize,
            members: checked.request.members.unwrap_or(defaults.members),
            threads: checked.request.threads.unwrap_or(0),
            window_s: WINDOW_S,
            work_dir: Some(ctx.work_dir.join("commission")),
            ..defaults
        }
        .check()?;
        let cancel = ctx.cancel_flag();
        let progress = |p: crate::commission::Progress| ctx.progress(p.phase.as_str(), p.done, p.total);
        let commissioned = crate::commission::run(&checked.machine, &healthy, &params, &progress, &cancel)?;
        let id = format!("commission-{}", ctx.id);
        models.install(&id, &commissioned.model_bytes, false)?;
        machines.add_candidate(checked.machine.id(), &id)?;
        let answer = JobAnswer {
            machine: checked.machine.id().to_string(),
            candidate_model_id: id,
            recordings: checked.recordings.iter().map(recording_used).collect(),
            report: commissioned.report,
        };
        Ok(serde_json::to_value(answer)?)
    })
}

/// The machine's uploaded recordings as the commissioning's healthy sources.
fn healthy_recordings(
    machines: &MachineStore,
    checked: &CheckedCommission,
) -> Vec<crate::commission::HealthyRecording> {
    let id = checked.machine.id();
    checked
        .recordings
        .iter()
        .map(|r| crate::commission::HealthyRecording {
            path: machines.root().join(machines.recording_relative_path(id, r)),
            channel: Some(r.channel.clone()).filter(|c| !c.is_empty()),
            rpm: r.rpm,
            sample_rate_hz: Some(r.sample_rate_hz),
            start_s: Some(r.start_s),
            end_s: Some(r.end_s),
        })
        .collect()
}

fn recording_used(r: &RecordingInfo) -> RecordingUsed {
    RecordingUsed {
        name: r.name.to_string(),
        sha256: r.sha256.clone(),
        rpm: r.rpm,
        sample_rate_hz: r.sample_rate_hz,
        duration_s: r.duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ShaftSpeed;

    #[test]
    fn speeds_are_thinned_keeping_both_ends() {
        let rpm = |r: f64| ShaftSpeed::from_rpm(r).unwrap();
        let many = OperatingSpeeds::Listed((1..=20).map(|i| rpm(f64::from(i) * 100.0)).collect());
        let picked = simulated_speeds(&many);
        let ends = (picked[0].round(), picked[picked.len() - 1].round());
        assert_eq!((picked.len(), ends), (MAX_SIMULATED_SPEEDS, (100.0, 2000.0)), "{picked:?}");
        let range = OperatingSpeeds::Range { low: rpm(600.0), high: rpm(1200.0) };
        let picked: Vec<f64> = simulated_speeds(&range).iter().map(|r| r.round()).collect();
        assert_eq!(picked, [600.0, 900.0, 1200.0]);
    }

    #[test]
    fn request_fields_are_checked_before_the_machine() {
        let dir = tempfile::tempdir().unwrap();
        let store = MachineStore::open(dir.path(), crate::machine_store::Quotas { per_machine: 1, total: 1 }).unwrap();
        let request = |value| CommissionRequest::from_json(value).and_then(|r| r.check(&store)).unwrap_err().field();
        assert_eq!(request(serde_json::json!({"machine": "m", "calls": 0})), "calls");
        assert_eq!(request(serde_json::json!({"machine": "m", "threads": 100000})), "threads");
        assert_eq!(request(serde_json::json!({"machine": "m"})), "id");
        assert_eq!(request(serde_json::json!({"machine": "m", "speed": 1})), "body");
    }
}
