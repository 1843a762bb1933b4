//! The job system against its contract: states, progress, cancellation, queue bounds, restarts, shutdown.

use super::*;
use std::time::Duration;

const GRACE: Duration = Duration::from_secs(10);

fn wait_for(manager: &JobManager, id: &str, want: impl Fn(&JobRecord) -> bool) -> JobRecord {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let record = manager.get(id).expect("job exists");
        if want(&record) {
            return record;
        }
        assert!(Instant::now() < deadline, "job {id} never reached the wanted state: {record:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn counting_job() -> JobFn {
    Arc::new(|request: &serde_json::Value, ctx: &JobContext| {
        let total = request["items"].as_u64().unwrap_or(3);
        for done in 1..=total {
            if ctx.is_cancelled() {
                anyhow::bail!("cancelled");
            }
            std::thread::sleep(Duration::from_millis(request["sleep_ms"].as_u64().unwrap_or(1)));
            ctx.progress("counting", done, total);
        }
        if request["fail"].as_bool().unwrap_or(false) {
            anyhow::bail!("asked to fail");
        }
        Ok(serde_json::json!({ "counted": total }))
    })
}

#[test]
fn a_job_runs_reports_progress_and_succeeds() {
    let dir = tempfile::tempdir().unwrap();
    let manager = JobManagerBuilder::new(dir.path()).kind("count", counting_job()).start().unwrap();
    let record = manager.submit("count", serde_json::json!({"items": 5})).unwrap();
    assert_eq!(record.state, JobState::Queued);
    let done = wait_for(&manager, &record.id, |r| r.state.is_finished());
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_eq!(done.result.unwrap()["counted"], 5);
    assert_eq!((done.progress.done, done.progress.total), (5, 5));
    let on_disk: JobRecord =
        serde_json::from_slice(&fs::read(dir.path().join("jobs").join(format!("{}.json", record.id))).unwrap())
            .unwrap();
    assert_eq!(on_disk.state, JobState::Succeeded);
}

#[test]
fn failures_and_cancellation_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let manager = JobManagerBuilder::new(dir.path()).kind("count", counting_job()).start().unwrap();
    let failing = manager.submit("count", serde_json::json!({"items": 1, "fail": true})).unwrap();
    let slow = manager.submit("count", serde_json::json!({"items": 1000, "sleep_ms": 5})).unwrap();
    let queued = manager.submit("count", serde_json::json!({"items": 1})).unwrap();
    let failed = wait_for(&manager, &failing.id, |r| r.state.is_finished());
    assert_eq!(failed.state, JobState::Failed);
    assert!(failed.error.unwrap().contains("asked to fail"));
    wait_for(&manager, &slow.id, |r| r.state == JobState::Running && r.progress.done > 0);
    assert_eq!(manager.cancel(&queued.id).unwrap().state, JobState::Cancelled);
    manager.cancel(&slow.id).unwrap();
    let cancelled = wait_for(&manager, &slow.id, |r| r.state.is_finished());
    assert_eq!(cancelled.state, JobState::Cancelled);
    assert!(matches!(manager.cancel(&slow.id), Err(JobError::AlreadyFinished { .. })));
    assert!(matches!(manager.cancel("job-nope"), Err(JobError::NotFound { .. })));
}

#[test]
fn a_full_queue_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // No workers can drain the queue while the first job sleeps.
    let manager = JobManagerBuilder::new(dir.path()).max_queued(1).kind("count", counting_job()).start().unwrap();
    let first = manager.submit("count", serde_json::json!({"items": 200, "sleep_ms": 5})).unwrap();
    wait_for(&manager, &first.id, |r| r.state == JobState::Running);
    manager.submit("count", serde_json::json!({"items": 1})).unwrap();
    assert!(matches!(
        manager.submit("count", serde_json::json!({"items": 1})),
        Err(JobError::QueueFull { limit: 1, .. })
    ));
    manager.cancel(&first.id).unwrap();
}

#[test]
fn a_restart_marks_interrupted_jobs_failed_and_requeues_waiting_ones() {
    let dir = tempfile::tempdir().unwrap();
    let jobs_dir = dir.path().join("jobs");
    fs::create_dir_all(&jobs_dir).unwrap();
    let base = JobRecord {
        id: "job-old-0001".into(),
        kind: "count".into(),
        state: JobState::Running,
        created_at: "2026-01-01T00:00:00Z".into(),
        started_at: Some("2026-01-01T00:00:01Z".into()),
        finished_at: None,
        progress: JobProgress { done: 3, total: 10, ..JobProgress::default() },
        request: serde_json::json!({"items": 10}),
        result: None,
        error: None,
    };
    let waiting = JobRecord { id: "job-old-0002".into(), state: JobState::Queued, started_at: None, ..base.clone() };
    for record in [&base, &waiting] {
        fs::write(jobs_dir.join(format!("{}.json", record.id)), serde_json::to_vec(record).unwrap()).unwrap();
    }
    fs::write(jobs_dir.join("garbage.json"), b"{not json").unwrap();
    let manager = JobManagerBuilder::new(dir.path()).kind("count", counting_job()).start().unwrap();
    let interrupted = manager.get("job-old-0001").unwrap();
    assert_eq!(interrupted.state, JobState::Failed);
    assert!(interrupted.error.unwrap().contains("interrupted"));
    assert_eq!((interrupted.progress.done, interrupted.progress.total), (3, 10), "the last saved progress is kept");
    let requeued = wait_for(&manager, "job-old-0002", |r| r.state.is_finished());
    assert_eq!(requeued.state, JobState::Succeeded);
}

/// A job that trains on `request["manifest"]` with `request["calls"]` calls and, when `request["cancel_after"]`
/// is given, raises its own cancellation flag once that many calls are done (a cancel arriving exactly then).
fn training_job() -> JobFn {
    Arc::new(|request: &serde_json::Value, ctx: &JobContext| {
        let calls = request["calls"].as_u64().unwrap_or(3) as usize;
        let cancel_after = request["cancel_after"].as_u64();
        let options = crate::training::run::TrainOptions {
            calls,
            window_s: 0.5,
            bearing: Some(crate::bearing::BearingGeometry::preset("6205-cwru-de")?),
            ..crate::training::run::TrainOptions::default()
        };
        let flag = ctx.cancel_flag();
        let trained = crate::training::run::train_from_manifests(
            &[PathBuf::from(request["manifest"].as_str().unwrap_or_default())],
            &options.check()?,
            &|done, total| {
                ctx.progress("training", done as u64, total as u64);
                if cancel_after == Some(done as u64) {
                    flag.store(true, Ordering::Relaxed);
                }
            },
            &flag,
        )?;
        Ok(serde_json::json!({ "calls": trained.history.len() }))
    })
}

/// Two groups of a healthy and an outer race record (noise, and noise with a BPFO-modulated 3 kHz tone), 2 s at
/// 12 kHz each: four 0.5 s windows per record.
fn tiny_training_manifest(dir: &std::path::Path) -> PathBuf {
    use rand::{Rng, SeedableRng};
    let fs = 12_000.0;
    let bpfo_hz = 3.5848 * 1797.0 / 60.0;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut rows = String::from("file,label,group,rpm,sample_rate_hz,channel\n");
    for group in ["a", "b"] {
        for (label, depth) in [("healthy", 0.0), ("outer_race", 0.8)] {
            let samples: Vec<f64> = (0..24_000)
                .map(|i| {
                    let t = i as f64 / fs;
                    let modulation = 1.0 + depth * (std::f64::consts::TAU * bpfo_hz * t).cos();
                    modulation * (std::f64::consts::TAU * 3000.0 * t).sin() * depth + rng.random_range(-0.5..0.5)
                })
                .collect();
            let file = format!("{group}-{label}.npy");
            crate::formats::npy::write_npy(&dir.join(&file), &samples, crate::formats::npy::NpyDtype::F64).unwrap();
            rows.push_str(&format!("{file},{label},{group},1797,12000,\n"));
        }
    }
    let manifest = dir.join("manifest.csv");
    fs::write(&manifest, rows).unwrap();
    manifest
}

#[test]
fn a_training_job_cancelled_during_its_search_stops_at_the_next_call() {
    let dir = tempfile::tempdir().unwrap();
    let data = tempfile::tempdir().unwrap();
    let manifest = tiny_training_manifest(data.path());
    let manager = JobManagerBuilder::new(dir.path()).kind("train", training_job()).start().unwrap();
    let whole = manager.submit("train", serde_json::json!({"manifest": manifest, "calls": 3})).unwrap();
    let whole = wait_for(&manager, &whole.id, |r| r.state.is_finished());
    assert_eq!(whole.state, JobState::Succeeded, "{whole:?}");
    assert_eq!(whole.result.unwrap()["calls"], 3);

    // Cancelled after call 2 of 200: no third call is reported and the job ends cancelled, without a model.
    let request = serde_json::json!({"manifest": manifest, "calls": 200, "cancel_after": 2});
    let cut = manager.submit("train", request).unwrap();
    let cut = wait_for(&manager, &cut.id, |r| r.state.is_finished());
    assert_eq!(cut.state, JobState::Cancelled, "{cut:?}");
    assert_eq!((cut.progress.done, cut.progress.total), (2, 200), "{cut:?}");
    assert!(cut.result.is_none());

    // Through the manager, as the service cancels: the search stops long before its 200 calls.
    let request = serde_json::json!({"manifest": manifest, "calls": 200});
    let running = manager.submit("train", request).unwrap();
    wait_for(&manager, &running.id, |r| r.state == JobState::Running && r.progress.done >= 1);
    manager.cancel(&running.id).unwrap();
    let cancelled = wait_for(&manager, &running.id, |r| r.state.is_finished());
    assert_eq!(cancelled.state, JobState::Cancelled, "{cancelled:?}");
    assert!(cancelled.progress.done < 200, "{cancelled:?}");
}

/// A job that counts until cancelled, reporting progress, and writes an output file per item.
fn endless_job() -> JobFn {
    Arc::new(|_request: &serde_json::Value, ctx: &JobContext| {
        let mut done = 0;
        while !ctx.is_cancelled() {
            done += 1;
            fs::write(ctx.work_dir.join(format!("part-{done}.bin")), b"partial")?;
            ctx.progress("counting", done, 1_000_000);
            std::thread::sleep(Duration::from_millis(2));
        }
        anyhow::bail!("cancelled after {done}")
    })
}

#[test]
fn a_shutdown_waits_for_the_worker_and_records_the_interruption() {
    let dir = tempfile::tempdir().unwrap();
    let manager = JobManagerBuilder::new(dir.path()).kind("endless", endless_job()).start().unwrap();
    let job = manager.submit("endless", serde_json::json!({})).unwrap();
    wait_for(&manager, &job.id, |r| r.state == JobState::Running && r.progress.done > 3);
    assert!(manager.shutdown(GRACE), "the worker stopped within the grace period");
    // The record on disk says what happened, written by the worker before shutdown returned.
    let path = dir.path().join("jobs").join(format!("{}.json", job.id));
    let on_disk: JobRecord = serde_json::from_slice(&fs::read(path).unwrap()).unwrap();
    assert_eq!(on_disk.state, JobState::Failed, "{on_disk:?}");
    let error = on_disk.error.unwrap();
    assert!(error.contains("shut down") && error.contains("files) was removed"), "{error}");
    assert!(!dir.path().join("jobs").join(&job.id).exists(), "the partial output is gone");
    assert!(matches!(manager.submit("endless", serde_json::json!({})), Err(JobError::ShuttingDown)));
    assert!(manager.shutdown(GRACE), "a second shutdown is harmless");
}

#[test]
fn a_job_that_ignores_cancellation_is_recorded_interrupted_at_the_deadline() {
    let dir = tempfile::tempdir().unwrap();
    let stuck: JobFn = Arc::new(|_: &serde_json::Value, ctx: &JobContext| {
        ctx.progress("stuck", 1, 2);
        std::thread::sleep(Duration::from_secs(3));
        Ok(serde_json::json!({}))
    });
    let manager = JobManagerBuilder::new(dir.path()).kind("stuck", stuck).start().unwrap();
    let job = manager.submit("stuck", serde_json::json!({})).unwrap();
    wait_for(&manager, &job.id, |r| r.state == JobState::Running);
    assert!(!manager.shutdown(Duration::from_millis(200)));
    let path = dir.path().join("jobs").join(format!("{}.json", job.id));
    let on_disk: JobRecord = serde_json::from_slice(&fs::read(path).unwrap()).unwrap();
    assert_eq!(on_disk.state, JobState::Failed);
    assert!(on_disk.error.unwrap().contains("grace period"));
}

#[test]
fn progress_reaches_the_disk_while_a_job_runs_and_a_restart_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let manager = JobManagerBuilder::new(dir.path()).kind("endless", endless_job()).start().unwrap();
    let job = manager.submit("endless", serde_json::json!({})).unwrap();
    let path = dir.path().join("jobs").join(format!("{}.json", job.id));
    let deadline = Instant::now() + Duration::from_secs(20);
    let saved = loop {
        let on_disk: JobRecord = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
        if on_disk.state == JobState::Running && on_disk.progress.done > 0 {
            break on_disk.progress;
        }
        assert!(Instant::now() < deadline, "progress never reached the disk: {on_disk:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(saved.total, 1_000_000);
    // A process killed here leaves the running record; the next start settles it with the saved progress.
    let copy = tempfile::tempdir().unwrap();
    let jobs_copy = copy.path().join("jobs");
    fs::create_dir_all(jobs_copy.join(&job.id)).unwrap();
    fs::write(jobs_copy.join(&job.id).join("part-1.bin"), b"partial").unwrap();
    let running = JobRecord { progress: saved.clone(), ..manager.get(&job.id).unwrap() };
    let running = JobRecord { state: JobState::Running, finished_at: None, error: None, ..running };
    fs::write(jobs_copy.join(format!("{}.json", job.id)), serde_json::to_vec(&running).unwrap()).unwrap();
    manager.shutdown(GRACE);
    let restarted = JobManagerBuilder::new(copy.path()).kind("endless", endless_job()).start().unwrap();
    let settled = restarted.get(&job.id).unwrap();
    assert_eq!(settled.state, JobState::Failed);
    assert_eq!(settled.progress.done, saved.done);
    assert!(settled.error.unwrap().contains("its partial output (1 file) was removed"));
    assert!(!jobs_copy.join(&job.id).exists());
    restarted.shutdown(GRACE);
}

#[test]
fn readers_never_wait_for_the_disk() {
    // Many submissions (each waiting for its fsync) while another thread lists: every list call returns at once
    // relative to the writes, and every submitted record is there and on disk at the end.
    let dir = tempfile::tempdir().unwrap();
    let manager = JobManagerBuilder::new(dir.path()).max_queued(1000).kind("count", counting_job()).start().unwrap();
    let submitter = {
        let manager = manager.clone();
        std::thread::spawn(move || {
            (0..40).map(|_| manager.submit("count", serde_json::json!({"items": 1})).unwrap().id).collect::<Vec<_>>()
        })
    };
    let mut lists = 0;
    while !submitter.is_finished() {
        let _ = manager.list();
        let _ = manager.state_counts();
        lists += 1;
    }
    let ids = submitter.join().unwrap();
    assert!(lists > ids.len(), "{lists} lists during {} submissions", ids.len());
    for id in &ids {
        wait_for(&manager, id, |r| r.state.is_finished());
        assert!(dir.path().join("jobs").join(format!("{id}.json")).is_file());
    }
    manager.shutdown(GRACE);
}

#[test]
fn the_work_runs_on_the_job_pool() {
    let dir = tempfile::tempdir().unwrap();
    let probe: JobFn = Arc::new(|_: &serde_json::Value, _: &JobContext| {
        let name = std::thread::current().name().unwrap_or("").to_string();
        Ok(serde_json::json!({ "threads": rayon::current_num_threads(), "thread": name }))
    });
    let manager = JobManagerBuilder::new(dir.path()).cpu_threads(3).kind("probe", probe).start().unwrap();
    let job = manager.submit("probe", serde_json::json!({})).unwrap();
    let done = wait_for(&manager, &job.id, |r| r.state.is_finished());
    let result = done.result.unwrap();
    assert_eq!(result["threads"], 3, "{result}");
    assert!(result["thread"].as_str().unwrap().starts_with("spall-job-cpu-"), "{result}");
    manager.shutdown(GRACE);
}

#[test]
fn errors_name_paths_relative_to_the_data_folder() {
    let dir = tempfile::tempdir().unwrap();
    let failing: JobFn = Arc::new(|_: &serde_json::Value, ctx: &JobContext| {
        anyhow::bail!("cannot read {}", ctx.work_dir.join("x.npy").display())
    });
    let manager = JobManagerBuilder::new(dir.path()).kind("fail", failing).start().unwrap();
    let job = manager.submit("fail", serde_json::json!({})).unwrap();
    let done = wait_for(&manager, &job.id, |r| r.state.is_finished());
    assert_eq!(done.error.unwrap(), format!("cannot read jobs/{}/x.npy", job.id));
    manager.shutdown(GRACE);
}
