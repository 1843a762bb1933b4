//! Commissioning: a machine's description and healthy recordings in, a validated candidate model and its report out.
//!
//! [`run`] is pure and synchronous (the CLI calls it directly, the service from a job):
//! 1. read and check every healthy recording ([`HealthyRecording`], through [`crate::formats`]) and split it in
//!    time: the first `1 - VALIDATION_FRACTION` (70 %) trains, the last 30 % is held out for the false-alarm
//!    count (the training part keeps at least one window per simulated group);
//! 2. choose the analysis rate from the physics ([`plan::choose_rate`]): the lowest of the sensor's rate, the
//!    healthy recordings' rates and 2.56 x twice the highest structural resonance; it must hold the highest envelope
//!    line the model reads at the top speed;
//! 3. plan the simulated set from the machine ([`plan::dataset_spec`]): its speeds, bearing and classes, outer race
//!    spalls inside ([0, 30] degrees from the load zone's centre) and outside ([30, 180]) the load zone, the rig
//!    randomised when the description gives none; generate it ([`crate::dataset`]) and a held-out set with its own
//!    seed;
//! 4. train the recommended recipe ([`TrainOptions::for_simulated_faults`]: line encoder without shaft lines, its
//!    tolerance and background fixed, linear SVM, the caller's window) as an ensemble of `members` (three by
//!    default), one member per draw of the simulated set (each with its own seed), each searched and fitted on its
//!    own draw ([`crate::training::ensemble::train_ensemble`]);
//! 5. validate ([`validate`]) and report ([`CommissionReport`]); the model's metadata records the machine and the
//!    report.
//!
//! [`TrainOptions::for_simulated_faults`]: crate::training::run::TrainOptions::for_simulated_faults

mod baseline;
mod healthy;
mod params;
pub mod plan;
mod report;
pub mod validate;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use healthy::{from_manifest, HealthyRecording, ReadHealthy, VALIDATION_FRACTION};
pub use params::{CommissionParams, CommissionValidParams, MAX_CALLS, MAX_MEMBERS};
pub use report::{
    ChosenParameters, CommissionReport, CommissionWarning, CommissionWarningCode, HealthyFalseAlarms,
    InnerCrossValidation, LineToBackground, Phase, PhaseTime, RecallRow, RecordingFalseAlarms,
};

use crate::dataset::{generate, DatasetError, DatasetSpec, GenerateOptions, Shard, MAX_SEED};
use crate::diagnosis::DiagnosisError;
use crate::machine::Machine;
use crate::model_file::{CommissionRecord, ModelFile, ModelFileError};
use crate::training::ensemble::train_ensemble;
use crate::training::run::{RunError, TrainOptions};

/// Why commissioning failed; each names the recording, field or phase at fault.
#[derive(Debug, thiserror::Error)]
pub enum CommissionError {
    #[error("commission setting '{field}': {message}")]
    Param { field: &'static str, message: String },
    #[error("no healthy recording given: commissioning needs at least one")]
    NoHealthy,
    #[error("{manifest}: line {line}, column '{column}': {message}")]
    HealthyManifest { manifest: String, line: u64, column: &'static str, message: String },
    #[error("healthy recording {index} ({file}), field '{field}': {message}")]
    Healthy { index: usize, file: String, field: &'static str, message: String },
    #[error(
        "the analysis rate {sample_rate_hz:.0} Hz cannot hold the highest envelope line the model reads \
         ({highest_envelope_hz:.0} Hz at the top speed): give a faster sensor or healthy recordings"
    )]
    RateTooLow { sample_rate_hz: f64, highest_envelope_hz: f64 },
    #[error("generating the simulated set: {0}")]
    Dataset(#[from] DatasetError),
    #[error("training: {0}")]
    Training(#[from] RunError),
    #[error("validating: {0}")]
    Diagnosis(#[from] DiagnosisError),
    #[error("writing the model: {0}")]
    ModelFile(#[from] ModelFileError),
    #[error("the healthy baseline: {0}")]
    Baseline(#[from] crate::baseline::BaselineError),
    #[error("bringing a healthy recording to the analysis rate: {0}")]
    Resample(#[from] crate::dsp::ResampleError),
    #[error("work folder: {0}")]
    Io(#[from] std::io::Error),
    #[error("{message}")]
    Internal { message: String },
    #[error("cancelled")]
    Cancelled,
}

/// Where a run is: its phase, and work done of the phase's total.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub phase: Phase,
    pub done: u64,
    pub total: u64,
}

/// A commissioned model: the `.spall` file's bytes (its metadata holds the machine and the report) and the report.
#[derive(Debug, Clone)]
pub struct Commissioned {
    pub model_bytes: Vec<u8>,
    pub report: CommissionReport,
}

/// Commission `machine` from its `healthy` recordings (module docs).
pub fn run(
    machine: &Machine,
    healthy: &[HealthyRecording],
    params: &CommissionValidParams,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> Result<Commissioned, CommissionError> {
    if params.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(params.threads)
            .build()
            .map_err(|e| CommissionError::Internal { message: format!("thread pool: {e}") })?;
        pool.install(|| run_here(machine, healthy, params, progress, cancel))
    } else {
        run_here(machine, healthy, params, progress, cancel)
    }
}

/// The work folder: the caller's, or a temporary one removed when this is dropped.
enum WorkDir {
    Given(PathBuf),
    Temporary(tempfile::TempDir),
}

impl WorkDir {
    fn new(given: Option<&Path>) -> Result<Self, CommissionError> {
        match given {
            Some(dir) => {
                std::fs::create_dir_all(dir)?;
                Ok(WorkDir::Given(dir.to_path_buf()))
            }
            None => Ok(WorkDir::Temporary(tempfile::Builder::new().prefix("spall-commission-").tempdir()?)),
        }
    }

    fn path(&self) -> &Path {
        match self {
            WorkDir::Given(dir) => dir,
            WorkDir::Temporary(dir) => dir.path(),
        }
    }
}

/// Times the phases of a run.
struct Clock {
    started: Instant,
    phase_started: Instant,
    phases: Vec<PhaseTime>,
}

impl Clock {
    fn new() -> Self {
        Self { started: Instant::now(), phase_started: Instant::now(), phases: Vec::new() }
    }

    fn finish(&mut self, phase: Phase) {
        self.phases.push(PhaseTime { phase, seconds: self.phase_started.elapsed().as_secs_f64() });
        self.phase_started = Instant::now();
    }
}

fn check_cancel(cancel: &AtomicBool) -> Result<(), CommissionError> {
    if cancel.load(Ordering::Relaxed) {
        Err(CommissionError::Cancelled)
    } else {
        Ok(())
    }
}

/// Seed offset of the held-out simulated set: its own draws of every nuisance factor.
const HELD_OUT_SEED_OFFSET: u64 = 0x5eed_0ff5;

fn run_here(
    machine: &Machine,
    healthy: &[HealthyRecording],
    params: &CommissionValidParams,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> Result<Commissioned, CommissionError> {
    let mut clock = Clock::new();
    // One simulated record per group needs `window_s` of each recording's training part; two groups.
    let read = healthy::read_all(healthy, 2.0 * params.window_s)?;
    let rate = plan::choose_rate(machine, &read)?;
    clock.finish(Phase::ReadHealthy);
    check_cancel(cancel)?;

    let work = WorkDir::new(params.work_dir.as_deref())?;
    let (spec, rate) = match &params.spec {
        None => {
            let spec = plan::dataset_spec(
                machine,
                &read,
                &rate,
                params.seed,
                params.window_s,
                params.samples_per_configuration,
            );
            (spec, rate)
        }
        Some(expert) => expert_spec(expert, &read, rate),
    };
    let held_out = held_out_spec(&spec, params.seed);
    let draws = draw_specs(&spec, params.members);
    let records = spec.check()?.record_count();
    let held_out_records = held_out.check()?.record_count();
    let total = records * draws.len() as u64 + held_out_records;
    let mut manifests = Vec::with_capacity(draws.len());
    for (m, draw) in draws.iter().enumerate() {
        let dir = work.path().join(format!("train-{}", m + 1));
        generate_set(draw, &dir, params, records * m as u64, total, progress, cancel)?;
        manifests.push(vec![dir.join("manifest.csv")]);
    }
    let held_out_dir = work.path().join("held-out");
    generate_set(&held_out, &held_out_dir, params, total - held_out_records, total, progress, cancel)?;
    clock.finish(Phase::Generate);

    let options = TrainOptions {
        calls: params.calls,
        seed: params.seed,
        window_s: params.window_s,
        bearing: Some(machine.bearing()),
        rig: format!("machine {} (commissioned from {} healthy recording(s))", machine.id(), read.len()),
        target_sample_rate_hz: Some(rate.sample_rate_hz),
        ..TrainOptions::for_simulated_faults()
    }
    .check()?;
    let train_progress = |done: usize, total: usize| {
        progress(Progress { phase: Phase::Train, done: done as u64, total: total as u64 });
    };
    let trained = train_ensemble(&manifests, &options, &train_progress, cancel)?;
    clock.finish(Phase::Train);
    check_cancel(cancel)?;

    let mut model = trained.to_model_file();
    model.metadata = model.metadata.with_baseline(baseline::fit(&read, rate.sample_rate_hz)?);
    let chosen = chosen_parameters(machine, params, &spec, &rate, records, held_out_records, &model)?;
    let mut report = validate_model(machine, &model, &read, &held_out_dir, chosen, progress)?;
    clock.finish(Phase::Validate);
    report.phases_s = clock.phases.clone();
    report.total_s = clock.started.elapsed().as_secs_f64();

    model.metadata.commission = Some(CommissionRecord { machine: machine.params().clone(), report: to_json(&report)? });
    let model_bytes = crate::model_file::ensemble_to_bytes(&model.metadata, &model.pipeline, &model.other_members)?;
    Ok(Commissioned { model_bytes, report })
}

/// An expert's spec with the healthy recordings' training parts as its healthy sources, and its own rate.
fn expert_spec(
    expert: &DatasetSpec,
    read: &[ReadHealthy],
    mut rate: plan::RateChoice,
) -> (DatasetSpec, plan::RateChoice) {
    let mut spec = expert.clone();
    spec.healthy = read.iter().map(plan::training_source).collect();
    rate.sample_rate_hz = spec.sample_rate_hz;
    rate.reason =
        format!("{:.0} Hz, the expert spec's rate (the physics would choose: {})", spec.sample_rate_hz, rate.reason);
    (spec, rate)
}

/// Seed step between the draws of one run's members: far apart (2^64 over the golden ratio), so that the draws of
/// runs with nearby seeds (0, 1, 2, ...) are disjoint, not shifted copies of each other.
const DRAW_SEED_STRIDE: u64 = 0x9e37_79b9_7f4a_7c15;

/// One spec per member: draw `m` is the planned set with seed `seed + m * DRAW_SEED_STRIDE`, kept to a spec's seeds
/// (at most [`MAX_SEED`]), its own simulated faults, nuisance factors and healthy segments; draw 0 is the plan
/// itself.
fn draw_specs(spec: &DatasetSpec, members: usize) -> Vec<DatasetSpec> {
    (0..members as u64)
        .map(|m| {
            let mut draw = spec.clone();
            draw.seed = spec.seed.wrapping_add(m.wrapping_mul(DRAW_SEED_STRIDE)) & MAX_SEED;
            draw
        })
        .collect()
}

/// The held-out simulated set: the same plan with its own seed and group names, one record per configuration, no
/// real healthy records (those are validated on the recordings' held-out parts).
fn held_out_spec(spec: &DatasetSpec, seed: u64) -> DatasetSpec {
    let mut held_out = spec.clone();
    held_out.name = "commission-held-out".into();
    held_out.seed = seed.wrapping_add(HELD_OUT_SEED_OFFSET) & MAX_SEED;
    held_out.samples_per_configuration = 1;
    for group in &mut held_out.groups {
        group.name = format!("held-out-{}", group.name);
        group.healthy_samples = 0;
    }
    held_out
}

fn generate_set(
    spec: &DatasetSpec,
    out_dir: &Path,
    params: &CommissionValidParams,
    offset: u64,
    total: u64,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> Result<(), CommissionError> {
    let valid = spec.check()?;
    let opts = GenerateOptions {
        base_dir: PathBuf::new(),
        out_dir: out_dir.to_path_buf(),
        shard: Shard::WHOLE,
        threads: params.threads,
    };
    let report = |done: u64, _total: u64| progress(Progress { phase: Phase::Generate, done: offset + done, total });
    match generate(&valid, &opts, &report, cancel) {
        Err(DatasetError::Cancelled) => Err(CommissionError::Cancelled),
        other => other.map(|_| ()).map_err(CommissionError::from),
    }
}

fn chosen_parameters(
    machine: &Machine,
    params: &CommissionValidParams,
    spec: &DatasetSpec,
    rate: &plan::RateChoice,
    records: u64,
    held_out_records: u64,
    model: &ModelFile,
) -> Result<ChosenParameters, CommissionError> {
    Ok(ChosenParameters {
        sample_rate_hz: rate.sample_rate_hz,
        sample_rate_reason: rate.reason.clone(),
        window_s: params.window_s,
        seed: params.seed,
        calls: params.calls,
        members: params.members,
        classes: machine.classes().to_vec(),
        simulated_speeds_rpm: spec.groups[0].speeds_rpm.clone(),
        static_loads_n: spec.groups.iter().flat_map(|g| g.static_loads_n.iter().copied()).collect(),
        outer_race_positions_deg: spec
            .groups
            .iter()
            .find(|g| g.faults.contains(&crate::domain::FaultLabel::OuterRace))
            .map_or_else(Vec::new, |g| g.outer_race_positions().iter().map(|d| [d.low(), d.high()]).collect()),
        rig: if machine.params().rig.is_some() { "machine" } else { "randomised" }.to_string(),
        validation_fraction: VALIDATION_FRACTION,
        simulated_records: records,
        held_out_simulated_records: held_out_records,
        encoder: to_json(&model.metadata.encoder)?,
        svm: to_json(&model.metadata.svm)?,
    })
}

/// A part of the metadata (or the report) as JSON.
fn to_json<T: serde::Serialize>(value: &T) -> Result<serde_json::Value, CommissionError> {
    serde_json::to_value(value).map_err(|e| CommissionError::Internal { message: format!("report: {e}") })
}

fn validate_model(
    machine: &Machine,
    model: &ModelFile,
    read: &[ReadHealthy],
    held_out_dir: &Path,
    chosen: ChosenParameters,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<CommissionReport, CommissionError> {
    progress(Progress { phase: Phase::Validate, done: 0, total: 3 });
    let false_alarms = validate::healthy_false_alarms(model, read, chosen.window_s)?;
    progress(Progress { phase: Phase::Validate, done: 1, total: 3 });
    let healthy_diagnoses = validate::healthy_diagnoses(model, read)?;
    progress(Progress { phase: Phase::Validate, done: 2, total: 3 });
    let (recall, simulated_lines) = validate::held_out_simulated(model, &held_out_dir.join("manifest.csv"))?;
    progress(Progress { phase: Phase::Validate, done: 3, total: 3 });
    let line_to_background = validate::line_to_background(machine.classes(), &simulated_lines, &healthy_diagnoses);
    let warnings = warnings(machine, read, &healthy_diagnoses, &false_alarms);
    Ok(CommissionReport {
        machine_id: machine.id().to_string(),
        cross_validation: InnerCrossValidation {
            mean_error: model.metadata.cross_validation.mean_error,
            fold_errors: model.metadata.cross_validation.fold_errors.clone(),
            member_mean_errors: match &model.metadata.ensemble {
                Some(ensemble) => ensemble.members.iter().map(|m| m.cross_validation.mean_error).collect(),
                None => vec![model.metadata.cross_validation.mean_error],
            },
        },
        chosen,
        healthy_label_false_alarms: false_alarms,
        held_out_simulated_recall: recall,
        line_to_background,
        warnings,
        phases_s: Vec::new(),
        total_s: 0.0,
    })
}

/// A line standing this many times above its background in a healthy recording is a clear line (the scale of
/// [`crate::diagnosis::LineEvidence`]: 1-3 is the noise floor, a clear fault line 10-50).
pub const CLEAR_LINE: f64 = 10.0;
/// Fewer held-out healthy windows than this give no usable false-alarm rate (one false alarm is 5 %).
pub const MIN_VALIDATION_WINDOWS: usize = 20;
/// An operating speed within this fraction of a healthy recording's speed counts as covered.
pub const SPEED_TOLERANCE: f64 = 0.05;

fn warnings(
    machine: &Machine,
    read: &[ReadHealthy],
    diagnoses: &[crate::diagnosis::RecordDiagnosis],
    false_alarms: &HealthyFalseAlarms,
) -> Vec<CommissionWarning> {
    let mut out = Vec::new();
    for (h, d) in read.iter().zip(diagnoses) {
        for class in machine.classes() {
            let Some(line) = validate::class_line(*class) else { continue };
            if let Some(value) = validate::line_value(&d.lines, line).filter(|v| *v >= CLEAR_LINE) {
                out.push(CommissionWarning {
                    code: CommissionWarningCode::HealthyShowsBearingLine,
                    message: format!(
                        "{}: its {} line stands {value:.1} times above the background (a clear line is {CLEAR_LINE} \
                         or more): is this bearing healthy?",
                        h.source.name(),
                        line.as_str()
                    ),
                });
            }
        }
    }
    if false_alarms.windows < MIN_VALIDATION_WINDOWS {
        out.push(CommissionWarning {
            code: CommissionWarningCode::TooLittleHealthyData,
            message: format!(
                "the held-out healthy parts give {} window(s) of {} s; a false-alarm rate needs at least \
                 {MIN_VALIDATION_WINDOWS}: record more healthy data (about {:.0} s more in all)",
                false_alarms.windows,
                diagnoses.first().map_or(0.0, |d| d.window_s),
                (MIN_VALIDATION_WINDOWS - false_alarms.windows) as f64 * diagnoses.first().map_or(1.0, |d| d.window_s)
                    / VALIDATION_FRACTION
            ),
        });
    }
    let window_s = diagnoses.first().map_or(1.0, |d| d.window_s);
    if let Some(c) = plan::ball_line_conflicts(machine, window_s).first() {
        out.push(CommissionWarning {
            code: CommissionWarningCode::BallLineNearRaceLine,
            message: format!("ball: {}", c.describe(window_s, machine.speeds().lowest().rpm())),
        });
    }
    for speed in plan::simulated_speeds_rpm(machine.speeds()) {
        let covered = read.iter().any(|h| (h.shaft.rpm() - speed).abs() <= SPEED_TOLERANCE * speed);
        if !covered {
            out.push(CommissionWarning {
                code: CommissionWarningCode::SpeedOutsideHealthy,
                message: format!(
                    "operating speed {speed:.0} rpm is more than {:.0} % from every healthy recording's speed: its \
                     simulated faults are mixed with the background of another speed",
                    100.0 * SPEED_TOLERANCE
                ),
            });
        }
    }
    out
}
