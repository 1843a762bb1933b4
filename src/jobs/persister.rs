//! The records on disk: loading them at start and the one thread that writes them.

use std::fs;
use std::sync::Arc;
use std::time::Duration;

use super::{worker, Entry, JobError, JobRecord, JobState, Shared};
use crate::persist::{now_rfc3339, remove_stale_temps, write_atomically};

/// Temporary record files older than this at start belong to a process that died while writing.
const STALE_TEMP_AGE: Duration = Duration::from_secs(60);

/// Load the records of an earlier run: a job that was running is marked failed (interrupted) and its partial output
/// removed; queued jobs are queued again. Runs before any thread of the job system starts.
pub(super) fn load_records(shared: &Arc<Shared>) -> Result<(), JobError> {
    let store_err = |source| JobError::Store { path: shared.dir.clone(), source };
    if let Ok(removed) = remove_stale_temps(&shared.dir, STALE_TEMP_AGE) {
        if !removed.is_empty() {
            tracing::info!(count = removed.len(), "removed temporary job records left by a stopped process");
        }
    }
    let mut records = Vec::new();
    for entry in fs::read_dir(&shared.dir).map_err(store_err)?.flatten() {
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") || !path.is_file() {
            continue;
        }
        let bytes = fs::read(&path).map_err(|source| JobError::Store { path: path.clone(), source })?;
        match serde_json::from_slice::<JobRecord>(&bytes) {
            Ok(record) => records.push(record),
            Err(source) => tracing::warn!(path = %path.display(), error = %source, "ignoring an unreadable job record"),
        }
    }
    records.sort_by(|a, b| a.created_at.cmp(&b.created_at).then(a.id.cmp(&b.id)));
    let mut inner = shared.lock();
    for mut record in records {
        match record.state {
            JobState::Running => {
                let removed = worker::discard_partial_output(shared, &record.id);
                record.state = JobState::Failed;
                record.finished_at = Some(now_rfc3339());
                record.error = Some(format!("interrupted: the service stopped while this job ran; {removed}"));
                write_record(shared, &record)
                    .map_err(|source| JobError::Store { path: shared.record_path(&record.id), source })?;
            }
            JobState::Queued => inner.queue.push_back(record.id.clone()),
            _ => {}
        }
        inner.jobs.insert(record.id.clone(), Entry::new(record, true));
    }
    Ok(())
}

fn write_record(shared: &Shared, record: &JobRecord) -> std::io::Result<()> {
    let bytes = serde_json::to_vec_pretty(record).map_err(std::io::Error::other)?;
    write_atomically(&shared.record_path(&record.id), &bytes)
}

/// Write every dirty record, newest snapshot last, until asked to stop with nothing left to write.
pub(super) fn persister_loop(shared: &Arc<Shared>) {
    loop {
        let batch: Vec<(JobRecord, u64)> = {
            let mut inner = shared.lock();
            while inner.dirty.is_empty() {
                if inner.persister_stop {
                    inner.persister_alive = false;
                    drop(inner);
                    shared.changed.notify_all();
                    return;
                }
                inner = shared.persist_ready.wait(inner).unwrap_or_else(|p| p.into_inner());
            }
            let ids = std::mem::take(&mut inner.dirty);
            ids.iter().filter_map(|id| inner.jobs.get(id)).map(|e| (e.record.clone(), e.version)).collect()
        };
        for (record, version) in batch {
            // The lock is released: the disk may take its time without holding up readers.
            let outcome = write_record(shared, &record);
            let mut inner = shared.lock();
            let Some(entry) = inner.jobs.get_mut(&record.id) else { continue };
            match outcome {
                Ok(()) if version > entry.written => {
                    entry.written = version;
                    entry.published = Some(record);
                }
                Ok(()) => {}
                Err(err) => {
                    tracing::error!(job = %record.id, error = %err, "could not write a job record");
                    entry.write_error = Some((version, err.to_string()));
                }
            }
        }
        shared.changed.notify_all();
    }
}
