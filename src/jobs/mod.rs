//! Background jobs, generic over their kind: a bounded queue, a fixed set of worker threads (never the async
//! runtime) whose work runs on one CPU pool, cancellation, progress, and job records that survive a restart.
//!
//! - Each job's record is the JSON file `<data_dir>/jobs/<id>.json`, written by [`crate::persist::write_atomically`]
//!   on every state change (and at most once a second for progress), so a crash leaves an old or a new record,
//!   never half of one. One persister thread does every write, from a snapshot taken under the jobs lock and
//!   written after it is released: no lock is held while the disk syncs, so `list`, `get` and the metrics never
//!   wait on a write, and the latest snapshot always lands last. `submit` and `cancel` return once their change is
//!   on disk.
//! - A job's outputs go to its own folder `<data_dir>/jobs/<id>/`; results and errors name paths relative to the
//!   data folder, never the server's absolute paths.
//! - A job still `running` when the process stopped (a crash, or a shutdown whose grace period ran out) is marked
//!   `failed` ("interrupted") at the next start, with its progress as last saved, and its partial output removed;
//!   `queued` jobs are queued again. [`JobManager::shutdown`] asks running jobs to stop and waits for the workers
//!   up to a deadline, so a job stopped by a shutdown records that itself.
//! - Kinds are registered with the builder as functions of the JSON request; [`training_set`] and [`commission`] are
//!   the service's kinds, each with its own request type and errors.

pub mod commission;
mod persister;
mod record;
pub mod training_set;
mod worker;

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub use record::{JobProgress, JobRecord, JobState};

use crate::persist::now_rfc3339;

/// How often a running job's progress is written to its record.
pub const PROGRESS_PERSIST_INTERVAL: Duration = Duration::from_secs(1);
/// How long `submit` and `cancel` wait for their record to reach the disk before they give up.
const DURABLE_WAIT: Duration = Duration::from_secs(30);

/// Errors of the job system itself (a job's own failure is recorded in its record instead).
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error("the job queue is full ({queued} waiting, limit {limit})")]
    QueueFull { queued: usize, limit: usize },
    #[error("no job with id '{id}'")]
    NotFound { id: String },
    #[error("job '{id}' has already {state}")]
    AlreadyFinished { id: String, state: &'static str },
    #[error("no work is registered for jobs of kind '{kind}'")]
    UnknownKind { kind: String },
    #[error("the service is shutting down and takes no new jobs")]
    ShuttingDown,
    #[error("job store at {path}: {source}")]
    Store { path: PathBuf, source: std::io::Error },
    #[error("job record of '{id}' could not be saved: {reason}")]
    NotDurable { id: String, reason: String },
}

/// What a job's work function sees: its folder, a cancellation flag, and a way to report progress.
#[derive(Debug, Clone)]
pub struct JobContext {
    pub id: String,
    /// A folder of its own for outputs, created before the job starts.
    pub work_dir: PathBuf,
    /// The same folder relative to the service's data folder: what results name.
    pub work_dir_relative: PathBuf,
    cancel: Arc<AtomicBool>,
    shared: Arc<Shared>,
    started: Instant,
}

impl JobContext {
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Report progress; cheap enough to call per item (it is written to the record at most once a second).
    pub fn progress(&self, phase: &str, done: u64, total: u64) {
        let elapsed_s = self.started.elapsed().as_secs_f64();
        let remaining_s = (done > 0 && total >= done).then(|| elapsed_s / done as f64 * (total - done) as f64);
        let mut inner = self.shared.lock();
        let Some(entry) = inner.jobs.get_mut(&self.id) else { return };
        entry.record.progress = JobProgress { done, total, elapsed_s, remaining_s, phase: phase.to_string() };
        if entry.progress_saved.elapsed() >= PROGRESS_PERSIST_INTERVAL {
            entry.progress_saved = Instant::now();
            inner.mark_dirty(&self.id);
            drop(inner);
            self.shared.persist_ready.notify_one();
        }
    }

    /// The cancellation flag, for work that polls it on other threads.
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.cancel)
    }

    /// Replace the service's absolute folders in `message` by paths relative to the data folder.
    pub fn relative_paths(&self, message: &str) -> String {
        self.shared.relative_paths(message)
    }
}

/// A job's work: given its request and context, a JSON result or an error for the record.
pub type JobFn = Arc<dyn Fn(&serde_json::Value, &JobContext) -> anyhow::Result<serde_json::Value> + Send + Sync>;

struct Entry {
    /// The job as it is now.
    record: JobRecord,
    /// The job as last written to disk: what readers see (with the live progress), so a state a client has seen
    /// is one a restart still shows. `None` until the first write.
    published: Option<JobRecord>,
    cancel: Arc<AtomicBool>,
    /// Bumped by every change that must reach the disk; `written` is the newest version the persister wrote.
    version: u64,
    written: u64,
    write_error: Option<(u64, String)>,
    progress_saved: Instant,
}

impl Entry {
    /// A job read from disk (`on_disk`) or just made (not yet written).
    fn new(record: JobRecord, on_disk: bool) -> Self {
        let cancel = Arc::new(AtomicBool::new(false));
        let written = u64::from(on_disk);
        let published = on_disk.then(|| record.clone());
        Self { record, published, cancel, version: written, written, write_error: None, progress_saved: Instant::now() }
    }

    /// What readers see: the published record, with the live progress while it runs.
    fn view(&self) -> Option<JobRecord> {
        let mut view = self.published.clone()?;
        if view.state == JobState::Running && self.record.state == JobState::Running {
            view.progress = self.record.progress.clone();
        }
        Some(view)
    }
}

#[derive(Default)]
struct Inner {
    jobs: BTreeMap<String, Entry>,
    queue: VecDeque<String>,
    /// Submitted jobs whose record is being made durable before they join the queue.
    pending: usize,
    dirty: BTreeSet<String>,
    shutting_down: bool,
    persister_stop: bool,
    persister_alive: bool,
    workers_alive: usize,
}

impl Inner {
    fn mark_dirty(&mut self, id: &str) {
        if let Some(entry) = self.jobs.get_mut(id) {
            entry.version += 1;
            self.dirty.insert(id.to_string());
        }
    }
}

struct Shared {
    inner: Mutex<Inner>,
    /// Workers wait here for queued jobs.
    work_ready: Condvar,
    /// The persister waits here for dirty records.
    persist_ready: Condvar,
    /// Signalled when a record was written and when a thread exits.
    changed: Condvar,
    dir: PathBuf,
    data_dir: PathBuf,
    max_queued: usize,
    kinds: BTreeMap<String, JobFn>,
    counter: AtomicU64,
    pool: rayon::ThreadPool,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared").field("dir", &self.dir).field("max_queued", &self.max_queued).finish()
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Inner> {
        // Records stay consistent under a poisoned lock: every update is a whole-field assignment.
        self.inner.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn wait_changed<'a>(&self, guard: MutexGuard<'a, Inner>, until: Instant) -> MutexGuard<'a, Inner> {
        let timeout = until.saturating_duration_since(Instant::now());
        self.changed.wait_timeout(guard, timeout).map(|(g, _)| g).unwrap_or_else(|p| p.into_inner().0)
    }

    fn record_path(&self, id: &str) -> PathBuf {
        self.dir.join(format!("{id}.json"))
    }

    fn relative_paths(&self, message: &str) -> String {
        let mut text = message.to_string();
        let mut prefixes = vec![self.data_dir.clone()];
        if let Ok(canonical) = self.data_dir.canonicalize() {
            prefixes.insert(0, canonical);
        }
        for prefix in prefixes {
            text = text.replace(&format!("{}/", prefix.display()), "");
        }
        text
    }

    /// Wait until version `version` of job `id` (or a newer one) is on disk.
    fn wait_durable(&self, id: &str, version: u64) -> Result<(), JobError> {
        let until = Instant::now() + DURABLE_WAIT;
        let mut inner = self.lock();
        loop {
            let Some(entry) = inner.jobs.get(id) else { return Ok(()) };
            if entry.written >= version {
                return Ok(());
            }
            if let Some((failed, reason)) = &entry.write_error {
                if *failed >= version {
                    return Err(JobError::NotDurable { id: id.to_string(), reason: reason.clone() });
                }
            }
            if Instant::now() >= until || !inner.persister_alive {
                let reason = "the record was not written in time".to_string();
                return Err(JobError::NotDurable { id: id.to_string(), reason });
            }
            inner = self.wait_changed(inner, until);
        }
    }
}

/// The job system: submit, inspect, cancel; a fixed number of worker threads run the work.
#[derive(Debug, Clone)]
pub struct JobManager {
    shared: Arc<Shared>,
}

/// Builder for the job system.
pub struct JobManagerBuilder {
    data_dir: PathBuf,
    workers: usize,
    max_queued: usize,
    cpu_threads: usize,
    kinds: BTreeMap<String, JobFn>,
}

impl std::fmt::Debug for JobManagerBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JobManagerBuilder").field("data_dir", &self.data_dir).field("workers", &self.workers).finish()
    }
}

impl JobManagerBuilder {
    pub fn new(data_dir: &Path) -> Self {
        Self { data_dir: data_dir.to_path_buf(), workers: 1, max_queued: 16, cpu_threads: 0, kinds: BTreeMap::new() }
    }

    /// Jobs running at once.
    pub fn workers(mut self, workers: usize) -> Self {
        self.workers = workers.max(1);
        self
    }

    pub fn max_queued(mut self, max_queued: usize) -> Self {
        self.max_queued = max_queued;
        self
    }

    /// Threads of the one CPU pool all jobs' work runs on (0: one per core).
    pub fn cpu_threads(mut self, threads: usize) -> Self {
        self.cpu_threads = threads;
        self
    }

    /// Register the work function for one kind of job.
    pub fn kind(mut self, kind: &str, work: JobFn) -> Self {
        self.kinds.insert(kind.to_string(), work);
        self
    }

    /// Load the records left by an earlier run, settle the interrupted ones, and start the threads.
    pub fn start(self) -> Result<JobManager, JobError> {
        let dir = self.data_dir.join("jobs");
        let store_err = |source| JobError::Store { path: dir.clone(), source };
        fs::create_dir_all(&dir).map_err(store_err)?;
        let threads = match self.cpu_threads {
            0 => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2),
            n => n,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("spall-job-cpu-{i}"))
            .build()
            .map_err(|e| store_err(std::io::Error::other(e)))?;
        let shared = Arc::new(Shared {
            inner: Mutex::new(Inner::default()),
            work_ready: Condvar::new(),
            persist_ready: Condvar::new(),
            changed: Condvar::new(),
            dir: dir.clone(),
            data_dir: self.data_dir.clone(),
            max_queued: self.max_queued,
            kinds: self.kinds,
            counter: AtomicU64::new(0),
            pool,
            threads: Mutex::new(Vec::new()),
        });
        persister::load_records(&shared)?;
        let mut handles = Vec::new();
        {
            let mut inner = shared.lock();
            inner.persister_alive = true;
            inner.workers_alive = self.workers;
        }
        let spawn = |name: String, body: fn(&Arc<Shared>)| {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new().name(name).spawn(move || body(&shared)).map_err(store_err)
        };
        handles.push(spawn("spall-job-persist".into(), persister::persister_loop)?);
        for worker in 0..self.workers {
            handles.push(spawn(format!("spall-job-{worker}"), worker::worker_loop)?);
        }
        *shared.threads.lock().unwrap_or_else(|p| p.into_inner()) = handles;
        Ok(JobManager { shared })
    }
}

impl JobManager {
    /// Queue a job of a registered kind; answers its record once the record is on disk. Waits on the disk: call it
    /// from a blocking thread.
    pub fn submit(&self, kind: &str, request: serde_json::Value) -> Result<JobRecord, JobError> {
        if !self.shared.kinds.contains_key(kind) {
            return Err(JobError::UnknownKind { kind: kind.to_string() });
        }
        let record = {
            let mut inner = self.shared.lock();
            if inner.shutting_down {
                return Err(JobError::ShuttingDown);
            }
            let queued = inner.queue.len() + inner.pending;
            if queued >= self.shared.max_queued {
                return Err(JobError::QueueFull { queued, limit: self.shared.max_queued });
            }
            let serial = self.shared.counter.fetch_add(1, Ordering::Relaxed);
            let id = format!("job-{}-{serial:04}", unique_stamp());
            let record = JobRecord {
                id: id.clone(),
                kind: kind.to_string(),
                state: JobState::Queued,
                created_at: now_rfc3339(),
                started_at: None,
                finished_at: None,
                progress: JobProgress::default(),
                request,
                result: None,
                error: None,
            };
            inner.jobs.insert(id.clone(), Entry::new(record.clone(), false));
            inner.mark_dirty(&id);
            inner.pending += 1;
            record
        };
        self.shared.persist_ready.notify_one();
        let durable = self.shared.wait_durable(&record.id, 1);
        let mut inner = self.shared.lock();
        inner.pending -= 1;
        if let Err(err) = durable {
            inner.jobs.remove(&record.id);
            return Err(err);
        }
        // Joins the queue only once its record is durable, so a worker never runs a job a crash would forget.
        if inner.jobs.get(&record.id).is_some_and(|e| e.record.state == JobState::Queued) {
            inner.queue.push_back(record.id.clone());
        }
        drop(inner);
        self.shared.work_ready.notify_one();
        Ok(record)
    }

    /// A job as last written to disk (with its live progress).
    pub fn get(&self, id: &str) -> Option<JobRecord> {
        self.shared.lock().jobs.get(id).and_then(Entry::view)
    }

    /// All jobs, oldest first, as [`JobManager::get`] shows them.
    pub fn list(&self) -> Vec<JobRecord> {
        let mut records: Vec<JobRecord> = self.shared.lock().jobs.values().filter_map(Entry::view).collect();
        records.sort_by(|a, b| a.created_at.cmp(&b.created_at).then(a.id.cmp(&b.id)));
        records
    }

    /// Cancel a queued job at once (returning once that is on disk), or ask a running one to stop at its next
    /// check. Waits on the disk: call it from a blocking thread.
    pub fn cancel(&self, id: &str) -> Result<JobRecord, JobError> {
        let mut inner = self.shared.lock();
        let entry = inner.jobs.get_mut(id).ok_or_else(|| JobError::NotFound { id: id.to_string() })?;
        if entry.record.state.is_finished() {
            return Err(JobError::AlreadyFinished { id: id.to_string(), state: entry.record.state.as_str() });
        }
        entry.cancel.store(true, Ordering::Relaxed);
        if entry.record.state != JobState::Queued {
            return entry.view().ok_or_else(|| JobError::NotFound { id: id.to_string() });
        }
        entry.record.state = JobState::Cancelled;
        entry.record.finished_at = Some(now_rfc3339());
        let record = entry.record.clone();
        inner.queue.retain(|q| q != id);
        inner.mark_dirty(id);
        let version = inner.jobs.get(id).map_or(0, |e| e.version);
        drop(inner);
        self.shared.persist_ready.notify_one();
        self.shared.wait_durable(id, version)?;
        Ok(record)
    }

    /// Jobs per state, for the metrics.
    pub fn state_counts(&self) -> Vec<(&'static str, i64)> {
        let inner = self.shared.lock();
        JobState::ALL
            .iter()
            .map(|state| {
                let count =
                    inner.jobs.values().filter_map(|e| e.published.as_ref()).filter(|r| r.state == *state).count();
                (state.as_str(), count as i64)
            })
            .collect()
    }

    /// Stop taking jobs, ask running ones to stop, and wait up to `grace` for the workers to record how their jobs
    /// ended and for every record to reach the disk. A job still running at the deadline is recorded as
    /// interrupted. Answers whether everything stopped in time. Safe to call more than once.
    pub fn shutdown(&self, grace: Duration) -> bool {
        let until = Instant::now() + grace;
        let mut inner = self.shared.lock();
        inner.shutting_down = true;
        for entry in inner.jobs.values() {
            if entry.record.state == JobState::Running {
                entry.cancel.store(true, Ordering::Relaxed);
            }
        }
        self.shared.work_ready.notify_all();
        while inner.workers_alive > 0 && Instant::now() < until {
            inner = self.shared.wait_changed(inner, until);
        }
        let workers_stopped = inner.workers_alive == 0;
        if !workers_stopped {
            worker::record_overrun(&self.shared, &mut inner, grace);
        }
        inner.persister_stop = true;
        self.shared.persist_ready.notify_all();
        // The persister drains what is dirty before it stops; give it a little past the deadline to do so.
        let flush_until = until.max(Instant::now() + Duration::from_secs(2));
        while inner.persister_alive && Instant::now() < flush_until {
            inner = self.shared.wait_changed(inner, flush_until);
        }
        let persisted = !inner.persister_alive;
        drop(inner);
        self.join_finished_threads();
        if !(workers_stopped && persisted) {
            tracing::warn!(workers_stopped, persisted, "job system did not stop within its grace period");
        }
        workers_stopped && persisted
    }

    fn join_finished_threads(&self) {
        let mut threads = self.shared.threads.lock().unwrap_or_else(|p| p.into_inner());
        let (finished, running): (Vec<_>, Vec<_>) = threads.drain(..).partition(|h| h.is_finished());
        *threads = running;
        for handle in finished {
            let _ = handle.join();
        }
    }
}

/// A stamp that differs between process runs, so job ids never collide with those of an earlier run.
fn unique_stamp() -> String {
    format!("{:x}", jiff::Timestamp::now().as_millisecond())
}

#[cfg(test)]
mod tests;
