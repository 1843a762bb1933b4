//! The worker threads: take a queued job, run its work on the job pool, record how it ended.

use std::fs;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, MutexGuard};
use std::time::{Duration, Instant};

use super::{Inner, JobContext, JobState, Shared};
use crate::persist::now_rfc3339;

/// A job taken from the queue by a worker.
struct Taken {
    id: String,
    kind: String,
    request: serde_json::Value,
    cancel: Arc<AtomicBool>,
}

pub(super) fn worker_loop(shared: &Arc<Shared>) {
    while let Some(job) = next_job(shared) {
        run_job(shared, job);
    }
    shared.lock().workers_alive -= 1;
    shared.changed.notify_all();
}

fn next_job(shared: &Shared) -> Option<Taken> {
    let mut inner = shared.lock();
    loop {
        if inner.shutting_down {
            return None;
        }
        if let Some(id) = inner.queue.pop_front() {
            let Some(entry) = inner.jobs.get_mut(&id) else { continue };
            entry.record.state = JobState::Running;
            entry.record.started_at = Some(now_rfc3339());
            let taken = Taken {
                id: id.clone(),
                kind: entry.record.kind.clone(),
                request: entry.record.request.clone(),
                cancel: Arc::clone(&entry.cancel),
            };
            inner.mark_dirty(&id);
            drop(inner);
            shared.persist_ready.notify_one();
            return Some(taken);
        }
        inner = shared.work_ready.wait(inner).unwrap_or_else(|p| p.into_inner());
    }
}

fn run_job(shared: &Arc<Shared>, job: Taken) {
    let work_dir_relative = PathBuf::from("jobs").join(&job.id);
    let ctx = JobContext {
        id: job.id.clone(),
        work_dir: shared.data_dir.join(&work_dir_relative),
        work_dir_relative,
        cancel: Arc::clone(&job.cancel),
        shared: Arc::clone(shared),
        started: Instant::now(),
    };
    tracing::info!(job = %job.id, kind = %job.kind, "job started");
    let outcome = match shared.kinds.get(&job.kind) {
        None => Err(anyhow::anyhow!("no work is registered for jobs of kind '{}'", job.kind)),
        Some(work) => fs::create_dir_all(&ctx.work_dir)
            .map_err(|e| anyhow::anyhow!("creating the job folder {}: {e}", ctx.work_dir_relative.display()))
            .and_then(|()| {
                // One pool for all job work: the dataset's and the training's parallel loops run on its threads.
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    shared.pool.install(|| work(&job.request, &ctx))
                }))
                .unwrap_or_else(|_| Err(anyhow::anyhow!("the job's work panicked; see the service log")))
            }),
    };
    let succeeded = outcome.is_ok() && !job.cancel.load(Ordering::Relaxed);
    let interrupted = !succeeded && shared.lock().shutting_down;
    // Outside the lock: removing a partial dataset can take a while.
    let removed = interrupted.then(|| discard_partial_output(shared, &job.id));
    let mut inner = shared.lock();
    if let Some(entry) = inner.jobs.get_mut(&job.id) {
        let record = &mut entry.record;
        record.finished_at = Some(now_rfc3339());
        record.progress.elapsed_s = ctx.started.elapsed().as_secs_f64();
        match (outcome, removed) {
            (Ok(result), _) if succeeded => {
                record.state = JobState::Succeeded;
                record.result = Some(result);
                record.progress.remaining_s = Some(0.0);
            }
            (_, Some(removed)) => {
                record.state = JobState::Failed;
                record.error = Some(format!("interrupted: the service shut down while this job ran; {removed}"));
            }
            (Ok(_), None) => record.state = JobState::Cancelled,
            (Err(_), None) if job.cancel.load(Ordering::Relaxed) => record.state = JobState::Cancelled,
            (Err(err), None) => {
                record.state = JobState::Failed;
                record.error = Some(shared.relative_paths(&crate::error_text::one_line(err.as_ref())));
            }
        }
        tracing::info!(job = %job.id, state = record.state.as_str(), "job finished");
        inner.mark_dirty(&job.id);
    }
    drop(inner);
    shared.persist_ready.notify_one();
}

/// Remove the output folder of a job that did not finish, and say what was done, for its record.
pub(super) fn discard_partial_output(shared: &Shared, id: &str) -> String {
    let dir = shared.dir.join(id);
    if !dir.exists() {
        return "it had written no output".to_string();
    }
    let count = count_files(&dir);
    let files = if count == 1 { "1 file".to_string() } else { format!("{count} files") };
    match fs::remove_dir_all(&dir) {
        Ok(()) => format!("its partial output ({files}) was removed"),
        Err(err) => {
            format!("its partial output in jobs/{id}/ ({files}) could not be removed ({err}); it is incomplete")
        }
    }
}

fn count_files(dir: &std::path::Path) -> usize {
    fs::read_dir(dir)
        .map(|listing| listing.flatten().map(|e| if e.path().is_dir() { count_files(&e.path()) } else { 1 }).sum())
        .unwrap_or(0)
}

/// At a shutdown whose grace period ran out: record the jobs still running as interrupted (their workers are still
/// inside the work and the process is about to exit, so their output is left as it is).
pub(super) fn record_overrun(shared: &Shared, inner: &mut MutexGuard<'_, Inner>, grace: Duration) {
    let running: Vec<String> =
        inner.jobs.iter().filter(|(_, e)| e.record.state == JobState::Running).map(|(id, _)| id.clone()).collect();
    for id in running {
        if let Some(entry) = inner.jobs.get_mut(&id) {
            entry.record.state = JobState::Failed;
            entry.record.finished_at = Some(now_rfc3339());
            entry.record.error = Some(format!(
                "interrupted: the service shut down and the job did not stop within the {} s grace period; its \
                 output in jobs/{id}/ is incomplete and listed in no manifest",
                grace.as_secs_f64()
            ));
        }
        inner.mark_dirty(&id);
    }
    shared.persist_ready.notify_all();
}
