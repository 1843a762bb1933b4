//! The models the service holds: loaded from the models folder, replaced atomically while serving, and kept in
//! step with the folder when several replicas share it.
//!
//! Readers take an `Arc` of a model and keep it for their whole request, so a swap never changes the model under
//! a request in flight; the old model is freed when its last request finishes. Every model that enters the store
//! (at start, by upload, or found by [`ModelStore::refresh`]) is checked the same way: the whole file
//! ([`crate::model_file::from_bytes`]) and a diagnosis of a built-in reference signal. An upload is written with
//! [`crate::persist::write_atomically`] before it is swapped in; a rejected upload leaves everything as it was.
//! Unloading renames the file aside (`<id>.spall.unloaded-<time>`, never over an earlier copy), so no model is
//! ever lost. The default model's id is remembered in `<models_dir>/DEFAULT` when an admin changes it.
//!
//! **Replicas.** `refresh` loads `.spall` files that are new or changed (by size, modification time and inode)
//! since it last looked, drops models whose file is gone, and follows `DEFAULT`. Uploads appear under their final
//! name only by an atomic rename, so a replica never reads a half-written upload; a file copied in by other means
//! is refused until its checksum is whole, and tried again when it changes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, SystemTime};

use serde::Serialize;

use crate::diagnosis::{diagnose, DiagnoseOptions};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::model_file::{self, ModelFile, ModelFileError, ModelMetadata};
use crate::persist::{move_aside, now_rfc3339, remove_stale_temps, write_atomically};

/// Most samples of the reference signal a model must diagnose before it is served (two of its windows).
pub const MAX_REFERENCE_SAMPLES: usize = 4_000_000;
const DEFAULT_FILE: &str = "DEFAULT";

/// Errors of the model store; each says which model and what went wrong.
#[derive(Debug, thiserror::Error)]
pub enum ModelStoreError {
    #[error("model id '{id}' is not allowed: use 1-64 letters, digits, '-', '_' or '.', not starting with '.'")]
    BadId { id: String },
    #[error("no model '{id}' is loaded")]
    NotFound { id: String },
    #[error("no default model is loaded")]
    NoDefault,
    #[error("model '{id}' is the default; make another model the default before unloading it")]
    IsDefault { id: String },
    #[error("model '{id}' is not a valid model file: {source}")]
    Invalid { id: String, source: ModelFileError },
    #[error("model '{id}' failed its check on the reference signal: {reason}")]
    FailedReference { id: String, reason: String },
    #[error("models folder {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// What identifies one version of a file on disk without reading it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Fingerprint {
    len: u64,
    modified: Option<SystemTime>,
    inode: u64,
}

impl Fingerprint {
    fn of(path: &Path) -> Option<Self> {
        let meta = std::fs::metadata(path).ok()?;
        #[cfg(unix)]
        let inode = std::os::unix::fs::MetadataExt::ino(&meta);
        #[cfg(not(unix))]
        let inode = 0;
        Some(Self { len: meta.len(), modified: meta.modified().ok(), inode })
    }
}

/// One loaded model.
#[derive(Debug)]
pub struct ServedModel {
    pub id: String,
    pub model: ModelFile,
    pub loaded_at: String,
    pub path: PathBuf,
    fingerprint: Option<Fingerprint>,
}

/// What `GET /v1/models/{id}` shows of a model.
#[derive(Debug, Clone, Serialize)]
pub struct ModelSummary {
    pub id: String,
    pub default: bool,
    pub loaded_at: String,
    pub metadata: ModelMetadata,
}

/// What one [`ModelStore::refresh`] changed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RefreshReport {
    pub loaded: Vec<String>,
    pub dropped: Vec<String>,
    pub rejected: Vec<String>,
    pub default_changed_to: Option<String>,
}

impl RefreshReport {
    pub fn changed(&self) -> bool {
        !self.loaded.is_empty() || !self.dropped.is_empty() || self.default_changed_to.is_some()
    }
}

#[derive(Debug, Default)]
struct Registry {
    models: BTreeMap<String, Arc<ServedModel>>,
    default: Option<String>,
}

/// The loaded models and which is the default.
#[derive(Debug)]
pub struct ModelStore {
    dir: PathBuf,
    registry: RwLock<Registry>,
    /// Files that failed their check, so a refresh logs each broken version once.
    rejected: Mutex<BTreeMap<String, Fingerprint>>,
    /// Temporary files older than this belong to a writer that died.
    stale_temp_age: Duration,
}

/// Model ids name files: keep them to a safe alphabet so no id can escape the models folder.
pub fn check_id(id: &str) -> Result<(), ModelStoreError> {
    let ok = !id.is_empty()
        && id.len() <= 64
        && !id.starts_with('.')
        && id.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(ModelStoreError::BadId { id: id.to_string() })
    }
}

/// Check a model completely: the file and a diagnosis of the reference signal.
fn validate(id: &str, bytes: &[u8]) -> Result<ModelFile, ModelStoreError> {
    let model =
        model_file::from_bytes(bytes).map_err(|source| ModelStoreError::Invalid { id: id.to_string(), source })?;
    check_on_reference_signal(&model)
        .map_err(|reason| ModelStoreError::FailedReference { id: id.to_string(), reason })?;
    Ok(model)
}

impl ModelStore {
    /// Load every `<id>.spall` of `dir` that passes the checks. A file that does not is logged and skipped (the
    /// service still starts and says in `/readyz` what is missing). The default is the id in `dir/DEFAULT` when
    /// that model loaded, else `default_id` when loaded. Temporary files of [`write_atomically`] older than
    /// `stale_temp_age` (every one, with `Duration::ZERO`, when no other process writes the folder) are leftovers
    /// of a killed writer and removed, now and at every refresh.
    pub fn open(dir: &Path, default_id: &str, stale_temp_age: Duration) -> Result<Self, ModelStoreError> {
        let io = |source| ModelStoreError::Io { path: dir.to_path_buf(), source };
        std::fs::create_dir_all(dir).map_err(io)?;
        let store = Self {
            dir: dir.to_path_buf(),
            registry: RwLock::new(Registry::default()),
            rejected: Mutex::default(),
            stale_temp_age,
        };
        store.refresh()?;
        let mut registry = store.write();
        if registry.default.is_none() && registry.models.contains_key(default_id) {
            registry.default = Some(default_id.to_string());
        }
        drop(registry);
        Ok(store)
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Registry> {
        // The registry is replaced by whole-field assignments only, so it is consistent even after a panic.
        self.registry.read().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, Registry> {
        self.registry.write().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The model `id`, or the default when `id` is `None`.
    pub fn get(&self, id: Option<&str>) -> Result<Arc<ServedModel>, ModelStoreError> {
        let registry = self.read();
        let id = match id {
            Some(id) => id.to_string(),
            None => registry.default.clone().ok_or(ModelStoreError::NoDefault)?,
        };
        registry.models.get(&id).cloned().ok_or(ModelStoreError::NotFound { id })
    }

    pub fn default_id(&self) -> Option<String> {
        self.read().default.clone()
    }

    pub fn summary(&self, model: &ServedModel) -> ModelSummary {
        summary_of(model, self.read().default.as_deref())
    }

    pub fn list(&self) -> Vec<ModelSummary> {
        let registry = self.read();
        registry.models.values().map(|m| summary_of(m, registry.default.as_deref())).collect()
    }

    /// Check an uploaded model, write it to the folder and swap it in. Returns the model and whether it is new.
    /// CPU and disk work: call from a blocking thread.
    pub fn install(&self, id: &str, bytes: &[u8], make_default: bool) -> Result<(ModelSummary, bool), ModelStoreError> {
        check_id(id)?;
        let model = validate(id, bytes)?;
        let path = self.dir.join(format!("{id}.spall"));
        write_atomically(&path, bytes).map_err(|source| ModelStoreError::Io { path: path.clone(), source })?;
        if make_default {
            let marker = self.dir.join(DEFAULT_FILE);
            write_atomically(&marker, id.as_bytes()).map_err(|source| ModelStoreError::Io { path: marker, source })?;
        }
        let fingerprint = Fingerprint::of(&path);
        let served = Arc::new(ServedModel { id: id.to_string(), model, loaded_at: now_rfc3339(), path, fingerprint });
        let created = {
            let mut registry = self.write();
            let created = registry.models.insert(id.to_string(), Arc::clone(&served)).is_none();
            if make_default || registry.default.is_none() {
                registry.default = Some(id.to_string());
            }
            created
        };
        tracing::info!(model = %id, created, make_default, "model installed");
        Ok((self.summary(&served), created))
    }

    /// Unload a model that is not the default; its file is renamed aside, not deleted.
    pub fn unload(&self, id: &str) -> Result<(), ModelStoreError> {
        check_id(id)?;
        let served = {
            let mut registry = self.write();
            if registry.default.as_deref() == Some(id) {
                return Err(ModelStoreError::IsDefault { id: id.to_string() });
            }
            registry.models.remove(id).ok_or_else(|| ModelStoreError::NotFound { id: id.to_string() })?
        };
        match move_aside(&served.path, ".unloaded") {
            Ok(aside) => tracing::info!(model = %id, aside = %aside.display(), "model unloaded"),
            // Another replica may have moved it already; the model is unloaded here either way.
            Err(err) => tracing::warn!(model = %id, error = %err, "unloaded, but its file could not be renamed aside"),
        }
        Ok(())
    }

    /// Bring the store in step with the folder (see the module docs). Disk and CPU work: call from a blocking
    /// thread. A model whose file is gone stays loaded while it is the default, so the service keeps answering.
    pub fn refresh(&self) -> Result<RefreshReport, ModelStoreError> {
        let mut report = RefreshReport::default();
        let on_disk = self.model_files()?;
        for (id, (path, fingerprint)) in &on_disk {
            let current = self.read().models.get(id).and_then(|m| m.fingerprint);
            let rejected = self.rejected.lock().unwrap_or_else(|p| p.into_inner()).get(id).copied();
            if current == Some(*fingerprint) || rejected == Some(*fingerprint) {
                continue;
            }
            match std::fs::read(path)
                .map_err(|e| e.to_string())
                .and_then(|b| validate(id, &b).map_err(|e| e.to_string()))
            {
                Ok(model) => {
                    let served = ServedModel {
                        id: id.clone(),
                        model,
                        loaded_at: now_rfc3339(),
                        path: path.clone(),
                        fingerprint: Some(*fingerprint),
                    };
                    self.write().models.insert(id.clone(), Arc::new(served));
                    self.rejected.lock().unwrap_or_else(|p| p.into_inner()).remove(id);
                    tracing::info!(model = %id, path = %path.display(), "model loaded");
                    report.loaded.push(id.clone());
                }
                Err(reason) => {
                    tracing::error!(model = %id, path = %path.display(), error = %reason, "model file skipped");
                    self.rejected.lock().unwrap_or_else(|p| p.into_inner()).insert(id.clone(), *fingerprint);
                    report.rejected.push(id.clone());
                }
            }
        }
        self.follow_default_file(&mut report);
        let mut registry = self.write();
        let gone: Vec<String> = registry
            .models
            .keys()
            .filter(|id| !on_disk.contains_key(*id) && registry.default.as_deref() != Some(id.as_str()))
            .cloned()
            .collect();
        for id in gone {
            registry.models.remove(&id);
            tracing::info!(model = %id, "model dropped: its file left the models folder");
            report.dropped.push(id);
        }
        drop(registry);
        if let Ok(removed) = remove_stale_temps(&self.dir, self.stale_temp_age) {
            if !removed.is_empty() {
                tracing::info!(files = ?removed, "removed temporary model files left by a stopped writer");
            }
        }
        Ok(report)
    }

    /// `<id>.spall` files of the folder with valid ids.
    fn model_files(&self) -> Result<BTreeMap<String, (PathBuf, Fingerprint)>, ModelStoreError> {
        let listing =
            std::fs::read_dir(&self.dir).map_err(|source| ModelStoreError::Io { path: self.dir.clone(), source })?;
        let mut files = BTreeMap::new();
        for path in listing.flatten().map(|e| e.path()) {
            if path.extension().and_then(|e| e.to_str()) != Some("spall") || !path.is_file() {
                continue;
            }
            let Some(id) = path.file_stem().and_then(|s| s.to_str()).map(str::to_string) else { continue };
            if check_id(&id).is_err() {
                continue;
            }
            if let Some(fingerprint) = Fingerprint::of(&path) {
                files.insert(id, (path, fingerprint));
            }
        }
        Ok(files)
    }

    fn follow_default_file(&self, report: &mut RefreshReport) {
        let Ok(text) = std::fs::read_to_string(self.dir.join(DEFAULT_FILE)) else { return };
        let wanted = text.trim().to_string();
        let mut registry = self.write();
        if registry.models.contains_key(&wanted) && registry.default.as_deref() != Some(wanted.as_str()) {
            tracing::info!(model = %wanted, "default model follows the models folder's DEFAULT");
            registry.default = Some(wanted.clone());
            report.default_changed_to = Some(wanted);
        }
    }
}

fn summary_of(model: &ServedModel, default: Option<&str>) -> ModelSummary {
    ModelSummary {
        id: model.id.clone(),
        default: default == Some(model.id.as_str()),
        loaded_at: model.loaded_at.clone(),
        metadata: model.model.metadata.clone(),
    }
}

/// A seeded synthetic record the model must be able to diagnose: impulses repeating at the bearing's BPFO exciting a
/// resonance, in noise, two training windows at the model's training rate and speed. Only the arithmetic is checked
/// (finite scores that sum to 1), not the label: the model's accuracy is what its metadata reports. A model whose
/// window needs more than [`MAX_REFERENCE_SAMPLES`] is refused rather than computed for.
pub fn reference_signal(model: &ModelFile) -> Result<(Vec<f64>, SampleRate, ShaftSpeed), String> {
    let t = &model.metadata.training;
    let fs = t.sample_rate_hz_range.high().hz();
    let rpm = 0.5 * (t.shaft_speed_rpm_range.low().rpm() + t.shaft_speed_rpm_range.high().rpm());
    let rate = SampleRate::new(fs).map_err(|e| format!("its training sample rate: {e}"))?;
    let shaft = ShaftSpeed::from_rpm(rpm).map_err(|e| format!("its training shaft speed: {e}"))?;
    let window_samples = t.window_s * fs;
    if !(window_samples.is_finite() && window_samples * 2.0 <= MAX_REFERENCE_SAMPLES as f64) {
        return Err(format!(
            "its {} s window at {fs} Hz is {window_samples} samples; two windows must fit in {MAX_REFERENCE_SAMPLES}",
            t.window_s
        ));
    }
    let bpfo_hz = model.metadata.bearing.characteristic_frequencies_hz(shaft).bpfo;
    #[allow(
        clippy::cast_possible_truncation,
        reason = "window_samples is checked above to be at most MAX_REFERENCE_SAMPLES / 2"
    )]
    let n = (window_samples.round() as usize).max(1024) * 2;
    let resonance_hz = 0.3 * fs;
    // A fixed linear congruential sequence stands in for noise: the check must not depend on a random draw.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let samples = (0..n)
        .map(|i| {
            let time = i as f64 / fs;
            let since = time % (1.0 / bpfo_hz);
            let impulse = (-since * 800.0).exp() * (std::f64::consts::TAU * resonance_hz * since).sin();
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            let noise = ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
            impulse + 0.2 * noise
        })
        .collect();
    Ok((samples, rate, shaft))
}

fn check_on_reference_signal(model: &ModelFile) -> Result<(), String> {
    let (samples, rate, shaft) = reference_signal(model)?;
    let answer = diagnose(model, &samples, rate, shaft, DiagnoseOptions::default()).map_err(|e| e.to_string())?;
    let total: f64 = answer.scores.values().sum();
    if !answer.scores.values().all(|p| p.is_finite() && (0.0..=1.0 + 1e-9).contains(p)) || (total - 1.0).abs() > 1e-6 {
        return Err(format!("its scores {:?} are not probabilities summing to 1", answer.scores));
    }
    Ok(())
}
