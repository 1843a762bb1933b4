//! Shared by the service tests: seeded synthetic bearing signals, a small model trained on them, and the real
//! server started on port 0.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::bearing::BearingGeometry;
use spall::classifier::{Pipeline, SvmKernel, SvmParams};
use spall::domain::{FaultLabel, SampleRate, ShaftSpeed};
use spall::dsp::{envelope_spectrum, BandSelection, EnvelopeSpectrum};
use spall::features::BandParams;
use spall::http::{AppState, ServiceConfig};
use spall::model_file::{self, ModelMetadata, TrainingSummary};
use spall::training::search::{cross_validate, CandidateParams, TrainingSet, WindowSpectrum};

pub const FS_HZ: f64 = 12_000.0;
pub const RPM: f64 = 1797.0;

/// One second of a synthetic housing signal: for a fault, decaying 3 kHz bursts at the fault's rate (inner race
/// bursts modulated by the shaft turn), in white noise; healthy is noise and a weak shaft line.
pub fn synthetic_signal(label: FaultLabel, seconds: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
    let shaft_hz = RPM / 60.0;
    let rate_hz = match label {
        FaultLabel::OuterRace => orders.bpfo * shaft_hz,
        FaultLabel::InnerRace => orders.bpfi * shaft_hz,
        FaultLabel::Ball => orders.two_bsf * shaft_hz,
        FaultLabel::Healthy => 0.0,
    };
    let n = (seconds * FS_HZ) as usize;
    let phase = rng.random_range(0.0..1.0);
    (0..n)
        .map(|i| {
            let t = i as f64 / FS_HZ;
            let noise = rng.random_range(-1.0..1.0) * 0.5;
            let shaft = 0.05 * (std::f64::consts::TAU * shaft_hz * t).sin();
            if rate_hz == 0.0 {
                return noise + shaft;
            }
            let since = ((t * rate_hz + phase) % 1.0) / rate_hz;
            let modulation = if label == FaultLabel::InnerRace {
                1.0 + 0.6 * (std::f64::consts::TAU * shaft_hz * t).cos()
            } else {
                1.0
            };
            noise + shaft + 2.0 * modulation * (-since * 900.0).exp() * (std::f64::consts::TAU * 3000.0 * since).sin()
        })
        .collect()
}

/// The bytes of a `.spall` model for healthy / outer / inner race trained on [`synthetic_signal`]s.
pub fn synthetic_model_bytes(seed: u64) -> Vec<u8> {
    synthetic_model_bytes_with_window(seed, 1.0)
}

/// [`synthetic_model_bytes`] whose metadata gives `window_s` as its training window.
pub fn synthetic_model_bytes_with_window(seed: u64, window_s: f64) -> Vec<u8> {
    let classes = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];
    let rate = SampleRate::new(FS_HZ).unwrap();
    let shaft = ShaftSpeed::from_rpm(RPM).unwrap();
    let mut spectra = Vec::new();
    let mut labels = Vec::new();
    let mut per_label = BTreeMap::new();
    let mut per_group = BTreeMap::new();
    for (c, &label) in classes.iter().enumerate() {
        for k in 0..12u64 {
            let samples = synthetic_signal(label, 1.0, seed * 1000 + c as u64 * 100 + k);
            spectra.push(envelope_spectrum(&samples, rate, shaft, &BandSelection::WholeBand).unwrap());
            labels.push(label);
            *per_label.entry(label).or_insert(0) += 1;
            *per_group.entry(format!("synthetic-{}", k % 2)).or_insert(0) += 1;
        }
    }
    let encoder_params = BandParams::new(0.5, 30, 0.0);
    let svm_params = SvmParams::new(SvmKernel::Rbf { gamma: 0.05 }, 4.0).platt_seed(seed);
    let groups: Vec<String> = (0..spectra.len()).map(|i| format!("synthetic-{}", (i % 12) % 2)).collect();
    let set = TrainingSet::new(spectra.iter().map(WindowSpectrum::from).collect(), labels.clone(), groups).unwrap();
    let cv =
        cross_validate(&set, &CandidateParams { encoder: encoder_params.into(), svm: svm_params }, 0.0, 0.01).unwrap();
    let encoder = encoder_params.check().unwrap();
    let svm = svm_params.check().unwrap();
    let pipeline = Pipeline::fit(encoder, &svm, &spectra, &labels).unwrap();
    let training = TrainingSummary {
        manifest_hash: format!("synthetic-{seed}"),
        windows_per_label: per_label,
        windows_per_group: per_group,
        window_s,
        shaft_speed_rpm_range: [ShaftSpeed::from_rpm(RPM).unwrap(); 2].try_into().unwrap(),
        sample_rate_hz_range: [SampleRate::new(FS_HZ).unwrap(); 2].try_into().unwrap(),
    };
    let bearing = BearingGeometry::preset("6205-cwru-de").unwrap();
    let metadata = ModelMetadata::new(
        &pipeline,
        bearing,
        "synthetic test rig",
        training,
        cv,
        "2026-12-13T00:00:00Z".parse().unwrap(),
    );
    model_file::to_bytes(&metadata, &pipeline).unwrap()
}

/// Samples as the little-endian f32 body of a binary diagnose request.
pub fn f32_body(samples: &[f64]) -> Vec<u8> {
    samples.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect()
}

/// A running server on a loopback port, with its folders.
pub struct TestServer {
    pub base: String,
    pub state: AppState,
    pub models_dir: tempfile::TempDir,
    pub data_dir: tempfile::TempDir,
    handle: tokio::task::JoinHandle<()>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl TestServer {
    /// Start the real router on 127.0.0.1:0 with `default.spall` (when given) in a fresh models folder.
    pub async fn start(default_model: Option<&[u8]>, admin_token: Option<&str>, extra: &[&str]) -> Self {
        let models_dir = tempfile::tempdir().unwrap();
        let data_dir = tempfile::tempdir().unwrap();
        if let Some(bytes) = default_model {
            std::fs::write(models_dir.path().join("default.spall"), bytes).unwrap();
        }
        Self::start_in(models_dir, data_dir, admin_token, extra).await
    }

    pub async fn start_in(
        models_dir: tempfile::TempDir,
        data_dir: tempfile::TempDir,
        admin_token: Option<&str>,
        extra: &[&str],
    ) -> Self {
        let config = config(models_dir.path(), data_dir.path(), admin_token, extra);
        Self::launch(config, models_dir, data_dir).await
    }

    /// A replica: the real router over the models folder `models` (shared with other replicas), with a data folder
    /// of its own. Its `models_dir` is an unused folder; the replica reads and writes `models`.
    pub async fn start_replica(models: &Path, admin_token: Option<&str>, extra: &[&str]) -> Self {
        let data_dir = tempfile::tempdir().unwrap();
        let config = config(models, data_dir.path(), admin_token, extra);
        Self::launch(config, tempfile::tempdir().unwrap(), data_dir).await
    }

    async fn launch(config: ServiceConfig, models_dir: tempfile::TempDir, data_dir: tempfile::TempDir) -> Self {
        let state = tokio::task::spawn_blocking(move || AppState::build(config)).await.unwrap().unwrap();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let router = spall::http::router(state.clone());
        let limits = spall::http::ServerLimits::of(&state);
        let handle = tokio::spawn(async move {
            spall::http::serve(listener, router, limits, async {
                let _ = stopped.await;
            })
            .await
            .unwrap();
        });
        Self { base, state, models_dir, data_dir, handle, stop: Some(stop) }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// Graceful shutdown; returns the folders so a test can start again on them.
    pub async fn stop(mut self) -> (tempfile::TempDir, tempfile::TempDir) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let handle = std::mem::replace(&mut self.handle, tokio::spawn(async {}));
        handle.await.unwrap();
        let state = self.state.clone();
        tokio::task::spawn_blocking(move || state.shutdown(std::time::Duration::from_secs(10))).await.unwrap();
        let models = std::mem::replace(&mut self.models_dir, tempfile::tempdir().unwrap());
        let data = std::mem::replace(&mut self.data_dir, tempfile::tempdir().unwrap());
        (models, data)
    }
}

/// The service configuration for a test: its folders, port 0, and flags as on the command line.
pub fn config(models_dir: &Path, data_dir: &Path, admin_token: Option<&str>, extra: &[&str]) -> ServiceConfig {
    use clap::Parser;
    #[derive(Parser)]
    struct Args {
        #[command(flatten)]
        config: ServiceConfig,
    }
    let mut argv: Vec<String> = vec![
        "spall".into(),
        "--addr".into(),
        "127.0.0.1:0".into(),
        "--models-dir".into(),
        models_dir.display().to_string(),
        "--data-dir".into(),
        data_dir.display().to_string(),
    ];
    if let Some(token) = admin_token {
        argv.push("--admin-token".into());
        argv.push(token.into());
    }
    argv.extend(extra.iter().map(|s| s.to_string()));
    Args::parse_from(argv).config
}

/// A 1 s window's envelope spectrum at 29.95 Hz shaft speed, with the line of `label` for the CWRU drive end
/// bearing (BPFO, BPFI or 2 x BSF, and two harmonics) over uniform noise: a class a tiny model can learn.
pub fn line_window(label: FaultLabel, rng: &mut impl Rng) -> EnvelopeSpectrum {
    let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
    let shaft_hz = 29.95;
    let frequency_step_hz = 1.0;
    let bins = 6001; // 12 kHz sampling: 0..=6 kHz
    let mut amplitude: Vec<f64> = (0..bins).map(|_| rng.random_range(0.0..0.25)).collect();
    let line = match label {
        FaultLabel::Healthy => None,
        FaultLabel::OuterRace => Some(orders.bpfo),
        FaultLabel::InnerRace => Some(orders.bpfi),
        FaultLabel::Ball => Some(orders.two_bsf),
    };
    if let Some(order) = line {
        for h in 1..=3 {
            let bin = (order * h as f64 * shaft_hz / frequency_step_hz).round() as usize;
            if bin < bins {
                amplitude[bin] += rng.random_range(0.6..1.0) / h as f64;
            }
        }
    }
    let min = amplitude.iter().copied().fold(f64::INFINITY, f64::min);
    let max = amplitude.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let normalised = amplitude.iter().map(|a| (a - min) / max).collect();
    EnvelopeSpectrum { frequency_step_hz, shaft_hz, amplitude, normalised, band: None }
}

/// `per_group` windows of each of `classes` from each of two bearings (groups `<label>-bearing-<b>`), seeded.
pub fn line_windows(
    classes: &[FaultLabel],
    per_group: usize,
    seed: u64,
) -> (Vec<EnvelopeSpectrum>, Vec<FaultLabel>, Vec<String>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut spectra, mut labels, mut groups) = (Vec::new(), Vec::new(), Vec::new());
    for &label in classes {
        for bearing in 0..2 {
            for _ in 0..per_group {
                spectra.push(line_window(label, &mut rng));
                labels.push(label);
                groups.push(format!("{label}-bearing-{bearing}"));
            }
        }
    }
    (spectra, labels, groups)
}

/// The model a search found on synthetic windows (1 s at 1797 rpm and 12 kHz), saved to `path` as a model file and
/// loaded back.
pub fn save_and_reload(
    result: &spall::training::search::SearchResult,
    set: &TrainingSet,
    bearing: BearingGeometry,
    path: &Path,
) -> spall::model_file::ModelFile {
    let (per_label, per_group) = set.counts();
    let training = TrainingSummary {
        manifest_hash: "synthetic".to_string(),
        windows_per_label: per_label,
        windows_per_group: per_group,
        window_s: 1.0,
        shaft_speed_rpm_range: [ShaftSpeed::from_rpm(1797.0).unwrap(); 2].try_into().unwrap(),
        sample_rate_hz_range: [SampleRate::new(12_000.0).unwrap(); 2].try_into().unwrap(),
    };
    let created = "2026-12-13T10:00:00Z".parse().unwrap();
    let metadata =
        ModelMetadata::new(&result.pipeline, bearing, "synthetic rig", training, result.best_scores.clone(), created);
    model_file::save(path, &metadata, &result.pipeline).unwrap();
    model_file::load(path).unwrap()
}

/// A response's status and JSON body (a panic naming the status and text when the body is not JSON); an error
/// status must come with the service's JSON content type.
pub async fn json_of(response: reqwest::Response) -> (u16, serde_json::Value) {
    let status = response.status().as_u16();
    let content_type = response.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_string();
    let text = response.text().await.unwrap();
    let value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("status {status}: not JSON ({e}): {text}"));
    if status >= 400 {
        assert_eq!(content_type, "application/json", "status {status}: {text}");
    }
    (status, value)
}

/// Whether a job's record says it has finished, one way or another.
pub fn job_finished(job: &serde_json::Value) -> bool {
    matches!(job["state"].as_str(), Some("succeeded" | "failed" | "cancelled"))
}

/// Polls the job at `url` until `done` says so, within `within` (a panic with the last record after it).
pub async fn wait_for_job(
    c: &reqwest::Client,
    url: &str,
    within: std::time::Duration,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let deadline = std::time::Instant::now() + within;
    loop {
        let (status, job) = json_of(c.get(url).send().await.unwrap()).await;
        assert_eq!(status, 200, "{job}");
        if done(&job) {
            return job;
        }
        assert!(std::time::Instant::now() < deadline, "job never finished: {job}");
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}
