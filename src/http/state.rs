//! The state every handler shares, built once from the configuration: models, jobs, pools, limits.

use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use tokio::sync::Semaphore;

use super::config::{ConfigError, Secret, ServiceConfig, Timeouts};
use super::error::ApiError;
use super::metrics::Metrics;
use crate::jobs::commission::{self, COMMISSION_JOB};
use crate::jobs::training_set::{self, TRAINING_SET_JOB};
use crate::jobs::{JobManager, JobManagerBuilder};
use crate::machine_store::{MachineStore, MachineStoreError, Quotas};
use crate::model_store::{ModelStore, ModelStoreError};

/// The folder of the data folder batch uploads are streamed to.
pub const UPLOADS_DIR: &str = "uploads";
/// One permit of the upload scratch space stands for this many bytes.
pub const UPLOAD_PERMIT_BYTES: u64 = 64 * 1024;

/// Shared state of every handler; cheap to clone. Its `Debug` never shows the admin token.
#[derive(Debug, Clone)]
pub struct AppState {
    pub config: Arc<ServiceConfig>,
    pub timeouts: Timeouts,
    pub admin_token: Option<Arc<Secret>>,
    pub metrics: Arc<Metrics>,
    pub jobs: JobManager,
    pub models: Arc<ModelStore>,
    pub machines: Arc<MachineStore>,
    /// Threads for diagnosis arithmetic, so the async runtime's threads only move bytes.
    pub cpu: Arc<rayon::ThreadPool>,
    /// Diagnoses running at once (one permit per record or batch).
    pub diagnose_permits: Arc<Semaphore>,
    /// Scratch space for batch uploads, one permit per [`UPLOAD_PERMIT_BYTES`].
    pub upload_space: Arc<Semaphore>,
    pub upload_permits_total: u32,
    poller: Arc<Poller>,
}

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("admin token file: {0}")]
    TokenFile(std::io::Error),
    #[error(transparent)]
    Models(#[from] ModelStoreError),
    #[error(transparent)]
    Machines(#[from] MachineStoreError),
    #[error(transparent)]
    Jobs(#[from] crate::jobs::JobError),
    #[error("data folder {path}: {source}")]
    DataDir { path: PathBuf, source: std::io::Error },
    #[error("diagnosis thread pool: {0}")]
    ThreadPool(String),
}

/// The thread that polls the models folder, and how to stop it.
#[derive(Debug, Default)]
struct Poller {
    stop: Mutex<bool>,
    wake: Condvar,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl AppState {
    /// Everything the handlers share, built from the configuration: models loaded, job workers started, the models
    /// folder polled when `SPALL_MODELS_POLL_S` is set.
    pub fn build(config: ServiceConfig) -> Result<Self, StartupError> {
        let timeouts = config.timeouts()?;
        let data_err = |path: &PathBuf| {
            let path = path.clone();
            move |source| StartupError::DataDir { path, source }
        };
        for dir in [config.data_dir.clone(), config.data_dir.join(UPLOADS_DIR)] {
            std::fs::create_dir_all(&dir).map_err(data_err(&dir))?;
        }
        // The data folder is this replica's own, so every scratch file in it belongs to a process that is gone.
        let uploads = config.data_dir.join(UPLOADS_DIR);
        let removed = crate::persist::remove_stale_files(&uploads, Duration::ZERO, |n| n.starts_with("upload-"))
            .map_err(data_err(&uploads))?;
        if !removed.is_empty() {
            tracing::info!(count = removed.len(), "removed upload scratch files left by a stopped process");
        }
        let admin_token = config.resolve_admin_token().map_err(StartupError::TokenFile)?.map(Arc::new);
        if admin_token.is_none() {
            tracing::warn!("no admin token configured (SPALL_ADMIN_TOKEN): admin routes answer 403");
        }
        // Alone on its models folder every temporary file is a leftover; shared, only old ones are.
        let temp_age = if timeouts.models_poll.is_some() { Duration::from_secs(60) } else { Duration::ZERO };
        let models = Arc::new(ModelStore::open(&config.models_dir, &config.default_model, temp_age)?);
        match models.default_id() {
            Some(id) => tracing::info!(model = %id, "default model"),
            None => tracing::warn!(
                dir = %config.models_dir.display(),
                wanted = %config.default_model,
                "no default model loaded: /readyz answers 503 until one is uploaded"
            ),
        }
        let quotas = Quotas { per_machine: config.machine_quota_bytes, total: config.recordings_quota_bytes };
        let machines = Arc::new(MachineStore::open(&config.data_dir, quotas)?);
        let jobs = JobManagerBuilder::new(&config.data_dir)
            .workers(config.max_running_jobs)
            .max_queued(config.max_queued_jobs)
            .cpu_threads(config.job_threads)
            .kind(TRAINING_SET_JOB, training_set::work(Arc::clone(&models), Arc::clone(&machines)))
            .kind(COMMISSION_JOB, commission::work(Arc::clone(&models), Arc::clone(&machines)))
            .start()?;
        let threads = match config.diagnosis_threads {
            0 => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2),
            n => n,
        };
        let cpu = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("spall-diagnose-{i}"))
            .build()
            .map_err(|e| StartupError::ThreadPool(e.to_string()))?;
        let upload_permits_total = u32::try_from((config.upload_space_bytes / UPLOAD_PERMIT_BYTES).max(1))
            .unwrap_or(u32::MAX)
            .min(u32::try_from(Semaphore::MAX_PERMITS).unwrap_or(u32::MAX));
        let state = Self {
            diagnose_permits: Arc::new(Semaphore::new(config.max_concurrent_diagnoses.max(1))),
            upload_space: Arc::new(Semaphore::new(upload_permits_total as usize)),
            upload_permits_total,
            config: Arc::new(config),
            timeouts,
            admin_token,
            metrics: Arc::new(Metrics::default()),
            jobs,
            models,
            machines,
            cpu: Arc::new(cpu),
            poller: Arc::new(Poller::default()),
        };
        if let Some(every) = timeouts.models_poll {
            state
                .start_polling(every)
                .map_err(|e| StartupError::DataDir { path: state.config.models_dir.clone(), source: e })?;
        }
        Ok(state)
    }

    fn start_polling(&self, every: Duration) -> std::io::Result<()> {
        let (models, metrics, poller) = (Arc::clone(&self.models), Arc::clone(&self.metrics), Arc::clone(&self.poller));
        let handle = std::thread::Builder::new().name("spall-models-poll".into()).spawn(move || loop {
            let stop = poller.stop.lock().unwrap_or_else(|p| p.into_inner());
            let (stop, _) = poller.wake.wait_timeout(stop, every).unwrap_or_else(|p| p.into_inner());
            if *stop {
                return;
            }
            drop(stop);
            match models.refresh() {
                Ok(report) if report.changed() => {
                    for _ in report.loaded.iter().chain(&report.dropped) {
                        metrics.record_model_swap();
                    }
                }
                Ok(_) => {}
                Err(err) => tracing::error!(error = %err, "polling the models folder failed"),
            }
        })?;
        *self.poller.thread.lock().unwrap_or_else(|p| p.into_inner()) = Some(handle);
        Ok(())
    }

    /// Stop the background threads: the models poller, then the jobs (waiting up to `grace` for running jobs to
    /// record how they ended). Answers whether everything stopped in time.
    pub fn shutdown(&self, grace: Duration) -> bool {
        *self.poller.stop.lock().unwrap_or_else(|p| p.into_inner()) = true;
        self.poller.wake.notify_all();
        if let Some(handle) = self.poller.thread.lock().unwrap_or_else(|p| p.into_inner()).take() {
            let _ = handle.join();
        }
        self.jobs.shutdown(grace)
    }

    /// Run CPU work on the diagnosis pool and wait for it without blocking the runtime.
    pub async fn run_cpu<T: Send + 'static>(&self, work: impl FnOnce() -> T + Send + 'static) -> Result<T, ApiError> {
        let (tx, rx) = tokio::sync::oneshot::channel();
        self.cpu.spawn(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work));
            let _ = tx.send(outcome);
        });
        match rx.await {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(_)) => Err(ApiError::internal("a diagnosis task panicked")),
            Err(_) => Err(ApiError::internal("a diagnosis task was dropped")),
        }
    }

    /// Run blocking work (disk waits, job submissions) off the runtime's threads.
    pub async fn run_blocking<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, ApiError> {
        tokio::task::spawn_blocking(work).await.map_err(|e| ApiError::internal(format!("a blocking task failed: {e}")))
    }
}
