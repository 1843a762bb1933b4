//! The `.spall` model file: a fitted [`Pipeline`] with the metadata that says what it is for and how it was made.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//!   offset  size  field
//!   0       8     magic "SPALLMDL"
//!   8       4     format version (u32), currently 4 (versions 1 to 3 still read: see [`FORMAT_VERSION`])
//!   12      8     metadata length m (u64)
//!   20      m     metadata, UTF-8 JSON (human-readable: `spall model inspect` prints it)
//!   20+m    8     payload length p (u64)
//!   28+m    p     payload: the first member's pipeline (encoder, scaler, SVM) in postcard
//!   28+m+p  8     members length q (u64)                                 (format 4 only)
//!   36+m+p  q     members: the other members' pipelines, a postcard list (format 4 only; empty list = one member)
//!   ...     4     CRC-32 (IEEE) of every byte before it
//! ```
//!
//! A model is an ensemble of one or more members ([`ModelFile::members`]), each a pipeline with its own encoder and
//! SVM parameters, trained on its own training set, all with the same classes, bearing, window and demodulation
//! band; its answer is the members' mean probability. A file of formats 1-3 is a one-member ensemble.
//!
//! Loading checks, in this order, magic, version (a newer format is refused by name), lengths against the file
//! size, the checksum, the metadata, the payload and that the two agree (classes, encoder and SVM parameters,
//! feature counts, for every member, and the member count against the metadata's `ensemble`). Every failure is a [`ModelFileError`]; nothing in a file can make loading panic or allocate
//! more than the file's own size. The checksum guards against damage, not tampering.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use jiff::Timestamp;
use serde::{Deserialize, Serialize};

use crate::baseline::HealthyBaseline;
use crate::bearing::BearingGeometry;
use crate::classifier::{ClassifierError, Diagnosis, Pipeline, SvmParams};
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::dsp::{BandSelection, EnvelopeSpectrum};
use crate::features::EncoderParams;

pub const MAGIC: [u8; 8] = *b"SPALLMDL";
/// Version 4: the members section after the payload (ensembles), and the metadata may carry the machine's healthy
/// baseline (`baseline`, [`HealthyBaseline`]; absent = none, as in every older file). Version 3 files (one
/// pipeline; the line encoder's settings say whether it reads the shaft lines), version 2 files (band or line
/// encoder, the lines always with the shaft lines) and version 1 files (band encoder only) are read and
/// converted to one-member ensembles.
pub const FORMAT_VERSION: u32 = 4;
/// The first format with a members section.
const FIRST_ENSEMBLE_FORMAT: u32 = 4;
/// Most members a model file may hold: each member is one more SVM evaluated per window.
pub const MAX_MEMBERS: usize = 64;
/// Largest model file read: real models are a few MB (support vectors of a few thousand windows).
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;
const HEADER_BYTES: usize = 8 + 4 + 8;

/// Errors from writing or reading a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    #[error("model file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("model file is {len} bytes, more than the {max} a model can be")]
    TooLarge { len: u64, max: u64 },
    #[error("not a spall model file: it starts with {found:02x?}, expected the magic bytes \"SPALLMDL\"")]
    Foreign { found: Vec<u8> },
    #[error("model file is truncated: the {what} needs {needed} bytes but only {available} remain")]
    Truncated { what: &'static str, needed: u64, available: u64 },
    #[error(
        "model file has format version {found}, newer than the {supported} this spall {spall_version} reads; \
         upgrade spall"
    )]
    NewerFormat { found: u32, supported: u32, spall_version: &'static str },
    #[error("model file has format version {found}, which no spall ever wrote")]
    UnknownVersion { found: u32 },
    #[error("model file has {extra} unexpected bytes after its checksum")]
    TrailingBytes { extra: u64 },
    #[error("model file is corrupted: checksum {stored:08x} stored, {computed:08x} computed")]
    Checksum { stored: u32, computed: u32 },
    #[error("model file metadata is invalid: {reason}")]
    Metadata { reason: String },
    #[error("model file payload is invalid: {reason}")]
    Payload { reason: String },
    #[error("model file metadata says {field} is {metadata} but the fitted model has {payload}")]
    Inconsistent { field: &'static str, metadata: String, payload: String },
}

/// The scores of the model's parameters on leave-one-group-out cross-validation of its training data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossValidationScores {
    /// Mean over folds of the fraction of validation windows misclassified.
    pub mean_error: f64,
    /// Mean over folds of the validation windows' mean log-loss (natural log).
    pub mean_log_loss: f64,
    /// What the search minimised: `mean_error + tie_break_weight * mean_log_loss`.
    pub objective: f64,
    /// Error of each held-out group.
    pub fold_errors: BTreeMap<String, f64>,
}

/// What the model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSummary {
    /// Hash of the training manifests (as given by the caller; hex).
    pub manifest_hash: String,
    /// Training windows per label.
    pub windows_per_label: BTreeMap<FaultLabel, usize>,
    /// Training windows per group (the physical bearing).
    pub windows_per_group: BTreeMap<String, usize>,
    /// Length of one window, seconds.
    pub window_s: f64,
    /// Lowest and highest shaft speed among the training records (`[low, high]` in rpm).
    pub shaft_speed_rpm_range: TrainingRange<ShaftSpeed>,
    /// Lowest and highest sample rate among the training records (`[low, high]` in Hz).
    pub sample_rate_hz_range: TrainingRange<SampleRate>,
}

/// The lowest and highest value of a quantity among the training records, `low <= high`. Serialised as
/// `[low, high]` in the quantity's own serialised unit (rpm for a [`ShaftSpeed`], Hz for a [`SampleRate`]), and parsed
/// back into the quantity, so a file cannot hold a range of impossible speeds or rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "[T; 2]",
    into = "[T; 2]",
    bound(serialize = "T: Serialize + Copy", deserialize = "T: Deserialize<'de> + Copy + Into<f64>")
)]
pub struct TrainingRange<T> {
    low: T,
    high: T,
}

/// A training range whose low end lies above its high end.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the range [{low}, {high}] has its low end above its high end")]
pub struct InvertedRange {
    pub low: f64,
    pub high: f64,
}

impl<T: Copy + Into<f64>> TrainingRange<T> {
    pub fn new(low: T, high: T) -> Result<Self, InvertedRange> {
        let (lo, hi): (f64, f64) = (low.into(), high.into());
        if lo <= hi {
            Ok(Self { low, high })
        } else {
            Err(InvertedRange { low: lo, high: hi })
        }
    }

    /// The range of `values`; `None` when there are none.
    pub fn spanning(values: impl IntoIterator<Item = T>) -> Option<Self> {
        values.into_iter().fold(None, |range, v| {
            let Some(Self { low, high }) = range else { return Some(Self { low: v, high: v }) };
            let below = v.into() < low.into();
            let above = v.into() > high.into();
            Some(Self { low: if below { v } else { low }, high: if above { v } else { high } })
        })
    }

    pub fn low(&self) -> T {
        self.low
    }

    pub fn high(&self) -> T {
        self.high
    }
}

impl<T: Copy + Into<f64>> TryFrom<[T; 2]> for TrainingRange<T> {
    type Error = InvertedRange;
    fn try_from([low, high]: [T; 2]) -> Result<Self, Self::Error> {
        Self::new(low, high)
    }
}

impl<T> From<TrainingRange<T>> for [T; 2] {
    fn from(range: TrainingRange<T>) -> Self {
        [range.low, range.high]
    }
}

impl TrainingRange<ShaftSpeed> {
    /// `[low, high]` in rpm, as the file stores it.
    pub fn rpm(&self) -> [f64; 2] {
        [self.low.rpm(), self.high.rpm()]
    }
}

impl TrainingRange<SampleRate> {
    /// `[low, high]` in Hz, as the file stores it.
    pub fn hz(&self) -> [f64; 2] {
        [self.low.hz(), self.high.hz()]
    }
}

/// Everything about a model except the fitted numbers, stored as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelMetadata {
    pub spall_version: String,
    /// When the model was trained; an RFC 3339 timestamp in the file, e.g. `2026-12-13T09:30:00Z`.
    #[serde(with = "rfc3339")]
    pub created_at: Timestamp,
    pub classes: Vec<FaultLabel>,
    /// The encoder: the thesis' bands (`span_orders`, `n_features`, `overlap`) or the bearing's lines.
    pub encoder: EncoderParams,
    /// The part of the record demodulated before the envelope spectrum; absent in older files = the whole band.
    #[serde(default)]
    pub demodulation: BandSelection,
    pub svm: SvmParams,
    /// The bearing the model is for.
    pub bearing: BearingGeometry,
    /// The machine or rig the model is for, free text.
    pub rig: String,
    pub training: TrainingSummary,
    pub cross_validation: CrossValidationScores,
    /// The machine's healthy baseline (format 4); `None` in older files and in models trained without healthy
    /// recordings as recorded. Kept apart from the pipeline: the verdict uses it, the classifier never does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<HealthyBaseline>,
    /// The machine a commissioned model is for and its validation report (`spall commission`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commission: Option<CommissionRecord>,
    /// The members of an ensemble (absent for a one-member model: `training` and `cross_validation` describe it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<EnsembleSummary>,
}

/// What a commissioned model records of its commissioning: the machine as described and the validation report
/// (`crate::commission::CommissionReport` as JSON: the report's type lives above this module).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommissionRecord {
    pub machine: crate::machine::MachineParams,
    pub report: serde_json::Value,
}

/// How the members of an ensemble were trained: one member per training set (a simulated-set draw), each with the
/// encoder and SVM parameters its own search chose. The metadata's `encoder`, `svm`, `training` and
/// `cross_validation` describe the first member.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSummary {
    /// One per member, in the file's member order.
    pub members: Vec<MemberSummary>,
}

/// One member of an ensemble.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberSummary {
    /// Hash of the member's training manifests (hex), as [`TrainingSummary::manifest_hash`].
    pub manifest_hash: String,
    /// Training windows per label.
    pub windows_per_label: BTreeMap<FaultLabel, usize>,
    /// The member's encoder.
    pub encoder: EncoderParams,
    pub svm: SvmParams,
    /// Leave-one-group-out scores of the member's parameters on its training set.
    pub cross_validation: CrossValidationScores,
}

impl ModelMetadata {
    /// Metadata for a fitted pipeline; classes and parameters are taken from it so they cannot disagree.
    pub fn new(
        pipeline: &Pipeline,
        bearing: BearingGeometry,
        rig: impl Into<String>,
        training: TrainingSummary,
        cross_validation: CrossValidationScores,
        created_at: Timestamp,
    ) -> Self {
        Self {
            spall_version: env!("CARGO_PKG_VERSION").to_string(),
            created_at,
            classes: pipeline.classes().to_vec(),
            encoder: pipeline.encoder().params(),
            demodulation: BandSelection::WholeBand,
            svm: pipeline.svm().params(),
            bearing,
            rig: rig.into(),
            training,
            cross_validation,
            commission: None,
            baseline: None,
            ensemble: None,
        }
    }

    /// The same metadata with the machine's healthy baseline.
    pub fn with_baseline(mut self, baseline: HealthyBaseline) -> Self {
        self.baseline = Some(baseline);
        self
    }

    /// The same metadata describing an ensemble of `members`.
    pub fn with_ensemble(mut self, members: Vec<MemberSummary>) -> Self {
        self.ensemble = Some(EnsembleSummary { members });
        self
    }

    /// The same metadata with the demodulation band the training windows were made with.
    pub fn with_demodulation(mut self, demodulation: BandSelection) -> Self {
        self.demodulation = demodulation;
        self
    }

    fn validate(&self) -> Result<(), ModelFileError> {
        let window_s = self.training.window_s;
        if !(window_s.is_finite() && window_s > 0.0) {
            let reason = format!("training.window_s is {window_s}, expected a positive number of seconds");
            return Err(ModelFileError::Metadata { reason });
        }
        if let Some(baseline) = &self.baseline {
            baseline.validate().map_err(|reason| ModelFileError::Metadata { reason })?;
        }
        Ok(())
    }
}

/// `created_at` as the file writes it: an RFC 3339 timestamp (UTC, `Z`), read by jiff's parser.
mod rfc3339 {
    use jiff::Timestamp;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    pub(super) fn serialize<S: Serializer>(at: &Timestamp, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(at)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Timestamp, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(|e| D::Error::custom(format!("created_at '{text}' is not an RFC 3339 timestamp: {e}")))
    }
}

/// A model read back from a file: its metadata and the fitted members, checked to agree.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    pub metadata: ModelMetadata,
    /// The first member.
    pub pipeline: Pipeline,
    /// The members after the first (empty for a one-member model).
    pub other_members: Vec<Pipeline>,
}

/// Every member's class probabilities for one window and their mean, the ensemble's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct MemberProbabilities {
    /// Mean over members, in the model's class order.
    pub mean: Vec<f64>,
    /// One row per member, in member order.
    pub members: Vec<Vec<f64>>,
}

impl ModelFile {
    /// A one-member model.
    pub fn single(metadata: ModelMetadata, pipeline: Pipeline) -> Self {
        Self { metadata, pipeline, other_members: Vec::new() }
    }

    /// Every member, the first first.
    pub fn members(&self) -> impl Iterator<Item = &Pipeline> {
        std::iter::once(&self.pipeline).chain(&self.other_members)
    }

    pub fn member_count(&self) -> usize {
        1 + self.other_members.len()
    }

    /// Every member's probabilities for one envelope spectrum (each member reads it with its own encoder), and
    /// their mean. `first` is the first member's features of it, when the caller has them already.
    pub fn member_probabilities(
        &self,
        spectrum: &EnvelopeSpectrum,
        first: Option<&[f64]>,
    ) -> Result<MemberProbabilities, ClassifierError> {
        let members: Vec<Vec<f64>> = self
            .members()
            .enumerate()
            .map(|(i, m)| match first.filter(|_| i == 0) {
                Some(features) => m.predict_proba_features(features),
                None => m.predict_proba_features(&m.encoder().encode(spectrum)?.features),
            })
            .collect::<Result<_, _>>()?;
        Ok(MemberProbabilities { mean: mean_rows(&members), members })
    }

    /// The ensemble's answer: per window, the members' mean probability of their answers `per_member` (one list of
    /// window answers per member, in member order).
    pub fn mean_answers(&self, per_member: &[Vec<Diagnosis>]) -> Vec<Diagnosis> {
        let classes = self.pipeline.classes();
        let windows = per_member.first().map_or(0, Vec::len);
        (0..windows)
            .map(|i| {
                let rows: Vec<Vec<f64>> =
                    per_member.iter().map(|d| classes.iter().map(|c| d[i].score(*c)).collect()).collect();
                Diagnosis::from_probabilities(classes, &mean_rows(&rows))
            })
            .collect()
    }

    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelFileError> {
        ensemble_to_bytes(&self.metadata, &self.pipeline, &self.other_members)
    }
}

/// The element-wise mean of equally long rows, summed in row order (one row is returned exactly).
fn mean_rows(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows.len() as f64;
    let width = rows.first().map_or(0, Vec::len);
    (0..width).map(|k| rows.iter().map(|r| r[k]).sum::<f64>() / n).collect()
}

/// Serialise a one-member model to the bytes of a `.spall` file.
pub fn to_bytes(metadata: &ModelMetadata, pipeline: &Pipeline) -> Result<Vec<u8>, ModelFileError> {
    ensemble_to_bytes(metadata, pipeline, &[])
}

/// Serialise a model of members `pipeline` (the first) and `others` to the bytes of a `.spall` file.
pub fn ensemble_to_bytes(
    metadata: &ModelMetadata,
    pipeline: &Pipeline,
    others: &[Pipeline],
) -> Result<Vec<u8>, ModelFileError> {
    check_members(metadata, pipeline, others)?;
    metadata.validate()?;
    let json = serde_json::to_vec_pretty(metadata).map_err(|e| ModelFileError::Metadata { reason: e.to_string() })?;
    let payload = postcard::to_allocvec(pipeline).map_err(|e| ModelFileError::Payload { reason: e.to_string() })?;
    let members = postcard::to_allocvec(others).map_err(|e| ModelFileError::Payload { reason: e.to_string() })?;
    let mut out = Vec::with_capacity(HEADER_BYTES + json.len() + 8 + payload.len() + 8 + members.len() + 4);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    out.extend_from_slice(&(members.len() as u64).to_le_bytes());
    out.extend_from_slice(&members);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Write a one-member model file with [`crate::persist::write_atomically`], so a crash never leaves half a model.
pub fn save(path: &Path, metadata: &ModelMetadata, pipeline: &Pipeline) -> Result<(), ModelFileError> {
    save_ensemble(path, metadata, pipeline, &[])
}

/// Write a model of members `pipeline` (the first) and `others`, as [`save`].
pub fn save_ensemble(
    path: &Path,
    metadata: &ModelMetadata,
    pipeline: &Pipeline,
    others: &[Pipeline],
) -> Result<(), ModelFileError> {
    let bytes = ensemble_to_bytes(metadata, pipeline, others)?;
    crate::persist::write_atomically(path, &bytes)
        .map_err(|source| ModelFileError::Io { path: path.to_path_buf(), source })
}

/// Read and check a model file.
pub fn load(path: &Path) -> Result<ModelFile, ModelFileError> {
    let io = |source| ModelFileError::Io { path: path.to_path_buf(), source };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_FILE_BYTES {
        return Err(ModelFileError::TooLarge { len, max: MAX_FILE_BYTES });
    }
    from_bytes(&std::fs::read(path).map_err(io)?)
}

/// The metadata of a model file as pretty JSON, after every check `load` makes (`spall model inspect FILE`).
pub fn inspect(path: &Path) -> Result<String, ModelFileError> {
    let model = load(path)?;
    let mut text = serde_json::to_string_pretty(&model.metadata)
        .map_err(|e| ModelFileError::Metadata { reason: e.to_string() })?;
    text.push('\n');
    Ok(text)
}

/// Cursor over the file's bytes that reports a short read as `Truncated`.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: u64, what: &'static str) -> Result<&'a [u8], ModelFileError> {
        let rest = &self.bytes[self.pos..];
        match usize::try_from(n).ok().and_then(|n| rest.get(..n)) {
            Some(taken) => {
                self.pos += taken.len();
                Ok(taken)
            }
            None => Err(ModelFileError::Truncated { what, needed: n, available: rest.len() as u64 }),
        }
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], ModelFileError> {
        let available = (self.bytes.len() - self.pos) as u64;
        let taken = self.take(N as u64, what)?;
        taken.try_into().map_err(|_| ModelFileError::Truncated { what, needed: N as u64, available })
    }

    fn u64(&mut self, what: &'static str) -> Result<u64, ModelFileError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
}

/// The checked sections of a file: its format version, metadata JSON, payload and (format 4) members.
struct Sections<'a> {
    version: u32,
    metadata: &'a [u8],
    payload: &'a [u8],
    members: Option<&'a [u8]>,
}

/// Parse and check the bytes of a `.spall` file.
pub fn from_bytes(bytes: &[u8]) -> Result<ModelFile, ModelFileError> {
    let sections = sections(bytes)?;
    let metadata: ModelMetadata =
        serde_json::from_slice(sections.metadata).map_err(|e| ModelFileError::Metadata { reason: e.to_string() })?;
    metadata.validate()?;
    let pipeline = decode_pipeline(sections.version, sections.payload)?;
    let other_members = match sections.members {
        None => Vec::new(),
        Some(bytes) => postcard::from_bytes::<Vec<Pipeline>>(bytes).map_err(|e| ModelFileError::Payload {
            reason: format!("the members section (pipelines after the first) does not decode: {e}"),
        })?,
    };
    check_members(&metadata, &pipeline, &other_members)?;
    Ok(ModelFile { metadata, pipeline, other_members })
}

/// Magic, version, lengths and checksum, in that order (module docs).
fn sections(bytes: &[u8]) -> Result<Sections<'_>, ModelFileError> {
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ModelFileError::TooLarge { len: bytes.len() as u64, max: MAX_FILE_BYTES });
    }
    let prefix = &bytes[..bytes.len().min(MAGIC.len())];
    if prefix != &MAGIC[..prefix.len()] || bytes.is_empty() {
        return Err(ModelFileError::Foreign { found: prefix.to_vec() });
    }
    let mut r = Reader { bytes, pos: 0 };
    r.take(MAGIC.len() as u64, "magic bytes")?;
    let version = u32::from_le_bytes(r.array("format version")?);
    if version > FORMAT_VERSION {
        return Err(ModelFileError::NewerFormat {
            found: version,
            supported: FORMAT_VERSION,
            spall_version: env!("CARGO_PKG_VERSION"),
        });
    }
    if version == 0 {
        return Err(ModelFileError::UnknownVersion { found: version });
    }
    let metadata_len = r.u64("metadata length")?;
    let metadata = r.take(metadata_len, "metadata")?;
    let payload_len = r.u64("payload length")?;
    let payload = r.take(payload_len, "payload")?;
    let members = if version >= FIRST_ENSEMBLE_FORMAT {
        let members_len = r.u64("members length")?;
        Some(r.take(members_len, "members")?)
    } else {
        None
    };
    let covered = r.pos;
    let stored = u32::from_le_bytes(r.array("checksum")?);
    if r.pos < bytes.len() {
        return Err(ModelFileError::TrailingBytes { extra: (bytes.len() - r.pos) as u64 });
    }
    let computed = crc32fast::hash(&bytes[..covered]);
    if stored != computed {
        return Err(ModelFileError::Checksum { stored, computed });
    }
    Ok(Sections { version, metadata, payload, members })
}

/// The pipeline of a payload of format `version`, older formats converted.
fn decode_pipeline(version: u32, payload: &[u8]) -> Result<Pipeline, ModelFileError> {
    let decoded = match version {
        1 => postcard::from_bytes::<crate::classifier::PipelineV1>(payload).map(|p| Ok(Pipeline::from(p))),
        2 => postcard::from_bytes::<crate::classifier::PipelineV2>(payload).map(Pipeline::try_from),
        _ => postcard::from_bytes::<Pipeline>(payload).map(Ok),
    };
    match decoded {
        Ok(Ok(p)) => Ok(p),
        Ok(Err(e)) => Err(ModelFileError::Payload { reason: format!("format {version} payload does not check: {e}") }),
        Err(e) => Err(ModelFileError::Payload {
            reason: format!("format {version} payload (encoder, scaler, SVM) does not decode: {e}"),
        }),
    }
}

/// Every member consistent in itself and with the metadata, and as many members as the metadata's `ensemble` lists.
fn check_members(metadata: &ModelMetadata, pipeline: &Pipeline, others: &[Pipeline]) -> Result<(), ModelFileError> {
    let count = 1 + others.len();
    if count > MAX_MEMBERS {
        return Err(ModelFileError::Payload {
            reason: format!("{count} members, more than the {MAX_MEMBERS} allowed"),
        });
    }
    let listed = metadata.ensemble.as_ref().map_or(1, |e| e.members.len());
    if listed != count {
        let (metadata, payload) = (format!("{listed} members"), format!("{count} members"));
        return Err(ModelFileError::Inconsistent { field: "ensemble.members", metadata, payload });
    }
    for member in std::iter::once(pipeline).chain(others) {
        if !member.is_consistent() {
            return Err(ModelFileError::Payload {
                reason: "the scaler, SVM and encoder disagree on the number of features or classes".to_string(),
            });
        }
    }
    check_agreement(metadata, pipeline)?;
    let Some(ensemble) = &metadata.ensemble else { return Ok(()) };
    for (summary, member) in ensemble.members.iter().zip(std::iter::once(pipeline).chain(others)) {
        let described = ModelMetadata {
            encoder: summary.encoder,
            svm: summary.svm,
            training: TrainingSummary {
                windows_per_label: summary.windows_per_label.clone(),
                ..metadata.training.clone()
            },
            ..metadata.clone()
        };
        check_agreement(&described, member).map_err(|e| match e {
            ModelFileError::Inconsistent { field, metadata, payload } => ModelFileError::Inconsistent {
                field: match field {
                    "encoder" => "ensemble.members.encoder",
                    "svm" => "ensemble.members.svm",
                    "classes" => "classes (of a member)",
                    _ => "ensemble.members.windows_per_label",
                },
                metadata,
                payload,
            },
            other => other,
        })?;
    }
    Ok(())
}

fn check_agreement(metadata: &ModelMetadata, pipeline: &Pipeline) -> Result<(), ModelFileError> {
    let inconsistent =
        |field, metadata: String, payload: String| Err(ModelFileError::Inconsistent { field, metadata, payload });
    if metadata.classes != pipeline.classes() {
        return inconsistent("classes", format!("{:?}", metadata.classes), format!("{:?}", pipeline.classes()));
    }
    if metadata.encoder != pipeline.encoder().params() {
        return inconsistent(
            "encoder",
            format!("{:?}", metadata.encoder),
            format!("{:?}", pipeline.encoder().params()),
        );
    }
    let trained_on: Vec<FaultLabel> = metadata.training.windows_per_label.keys().copied().collect();
    if trained_on != pipeline.classes() {
        return inconsistent(
            "training.windows_per_label",
            format!("windows of {trained_on:?}"),
            format!("classes {:?}", pipeline.classes()),
        );
    }
    let svm = pipeline.svm().params();
    if metadata.svm != svm {
        return inconsistent("svm", format!("{:?}", metadata.svm), format!("{svm:?}"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classifier::{Classifier, SvmKernel};
    use crate::features::BandParams;

    fn rpm(rpm: f64) -> ShaftSpeed {
        ShaftSpeed::from_rpm(rpm).unwrap()
    }

    fn hz(hz: f64) -> SampleRate {
        SampleRate::new(hz).unwrap()
    }

    fn timestamp(text: &str) -> Timestamp {
        text.parse().unwrap()
    }

    fn small_model() -> (ModelMetadata, Pipeline) {
        let pipeline = crate::classifier::pipeline_test_support::fitted_small();
        let training = TrainingSummary {
            manifest_hash: "9f2c".to_string(),
            windows_per_label: pipeline.classes().iter().map(|&c| (c, 4)).collect(),
            windows_per_group: [("bearing-a".to_string(), 6), ("bearing-b".to_string(), 6)].into_iter().collect(),
            window_s: 1.0,
            shaft_speed_rpm_range: [1730.0, 1797.0].map(rpm).try_into().unwrap(),
            sample_rate_hz_range: [12_000.0, 12_000.0].map(hz).try_into().unwrap(),
        };
        let cv = CrossValidationScores {
            mean_error: 0.25,
            mean_log_loss: 0.6,
            objective: 0.256,
            fold_errors: [("bearing-a".to_string(), 0.5), ("bearing-b".to_string(), 0.0)].into_iter().collect(),
        };
        let bearing = BearingGeometry::preset("6205-cwru-de").unwrap();
        let metadata =
            ModelMetadata::new(&pipeline, bearing, "CWRU drive end", training, cv, timestamp("2026-12-13T09:30:00Z"));
        (metadata, pipeline)
    }

    #[test]
    fn round_trip_is_bit_exact_in_predictions() {
        let (metadata, pipeline) = small_model();
        let bytes = to_bytes(&metadata, &pipeline).unwrap();
        let loaded = from_bytes(&bytes).unwrap();
        assert_eq!(loaded.metadata, metadata);
        assert_eq!(loaded.pipeline, pipeline);
        let (spectra, _) = crate::classifier::pipeline_test_support::set(5, 77);
        for (i, s) in spectra.iter().enumerate() {
            let a = pipeline.predict(s).unwrap();
            let b = loaded.pipeline.predict(s).unwrap();
            for ((la, pa), (lb, pb)) in a.scores.iter().zip(&b.scores) {
                assert_eq!(la, lb);
                assert_eq!(pa.to_bits(), pb.to_bits(), "spectrum {i}");
            }
        }
        // and through the file system
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.spall");
        save(&path, &metadata, &pipeline).unwrap();
        assert_eq!(load(&path).unwrap(), loaded);
        let text = inspect(&path).unwrap();
        assert_eq!(serde_json::from_str::<ModelMetadata>(&text).unwrap(), metadata);
        assert!(text.contains("\"rig\": \"CWRU drive end\""), "{text}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
    }

    #[test]
    fn every_single_byte_flip_is_rejected() {
        let (metadata, pipeline) = small_model();
        let bytes = to_bytes(&metadata, &pipeline).unwrap();
        for pos in 0..bytes.len() {
            for mask in [0x01u8, 0x80, 0xff] {
                let mut bad = bytes.clone();
                bad[pos] ^= mask;
                match from_bytes(&bad) {
                    Ok(_) => panic!("flip {mask:02x} at byte {pos} of {} accepted", bytes.len()),
                    Err(e) => {
                        let ok = matches!(
                            e,
                            ModelFileError::Foreign { .. }
                                | ModelFileError::NewerFormat { .. }
                                | ModelFileError::UnknownVersion { .. }
                                | ModelFileError::Truncated { .. }
                                | ModelFileError::TrailingBytes { .. }
                                | ModelFileError::Checksum { .. }
                        );
                        assert!(ok, "flip at byte {pos}: unexpected {e}");
                    }
                }
            }
        }
    }

    #[test]
    fn every_truncation_is_rejected() {
        let (metadata, pipeline) = small_model();
        let bytes = to_bytes(&metadata, &pipeline).unwrap();
        for len in 0..bytes.len() {
            let err = from_bytes(&bytes[..len]).unwrap_err();
            let ok = matches!(err, ModelFileError::Truncated { .. } | ModelFileError::Foreign { .. });
            assert!(ok, "truncated to {len}: {err}");
            if len >= MAGIC.len() {
                assert!(matches!(err, ModelFileError::Truncated { .. }), "truncated to {len}: {err}");
            }
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(from_bytes(&longer), Err(ModelFileError::TrailingBytes { extra: 1 })));
    }

    #[test]
    fn foreign_and_newer_files_say_so() {
        let err = from_bytes(b"PK\x03\x04 this is a zip").unwrap_err();
        assert!(matches!(err, ModelFileError::Foreign { .. }), "{err}");
        assert!(err.to_string().contains("not a spall model file"));
        let (metadata, pipeline) = small_model();
        let mut bytes = to_bytes(&metadata, &pipeline).unwrap();
        bytes[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        let err = from_bytes(&bytes).unwrap_err();
        assert!(
            matches!(err, ModelFileError::NewerFormat { found, supported: FORMAT_VERSION, .. } if found == FORMAT_VERSION + 1),
            "{err}"
        );
        assert!(err.to_string().contains("newer"), "{err}");
        let err = load(Path::new("../definitely/not/here.spall")).unwrap_err();
        assert!(err.to_string().contains("not/here.spall"), "{err}");
    }

    /// A file as an older format version (1-3: no members section) wrote it, with a right checksum.
    fn sealed_as_version(version: u32, metadata_json: &[u8], payload: &[u8]) -> Vec<u8> {
        assert!(version < FIRST_ENSEMBLE_FORMAT);
        seal(version, metadata_json, payload, None)
    }

    /// A file whose checksum is right but whose contents disagree must still be refused.
    fn reseal(metadata_json: &[u8], payload: &[u8]) -> Vec<u8> {
        seal(FORMAT_VERSION, metadata_json, payload, Some(&postcard::to_allocvec(&Vec::<Pipeline>::new()).unwrap()))
    }

    fn seal(version: u32, metadata_json: &[u8], payload: &[u8], members: Option<&[u8]>) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(metadata_json.len() as u64).to_le_bytes());
        out.extend_from_slice(metadata_json);
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(payload);
        if let Some(members) = members {
            out.extend_from_slice(&(members.len() as u64).to_le_bytes());
            out.extend_from_slice(members);
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// A second member: the small model's pipeline fitted on another draw of its training set.
    fn another_member() -> Pipeline {
        let (spectra, labels) = crate::classifier::pipeline_test_support::set(4, 91);
        let (_, pipeline) = small_model();
        let encoder = *pipeline.encoder();
        let svm = pipeline.svm().params().check().unwrap();
        Pipeline::fit(encoder, &svm, &spectra, &labels).unwrap()
    }

    fn member_summary(metadata: &ModelMetadata) -> MemberSummary {
        MemberSummary {
            manifest_hash: metadata.training.manifest_hash.clone(),
            windows_per_label: metadata.training.windows_per_label.clone(),
            encoder: metadata.encoder,
            svm: metadata.svm,
            cross_validation: metadata.cross_validation.clone(),
        }
    }

    /// An ensemble round-trips bit for bit, answers its members' mean (each member with its own encoder), and a
    /// file whose member count or members disagree with its metadata is refused, as is a format-3 file that claims
    /// members.
    #[test]
    fn an_ensemble_round_trips_and_answers_the_members_mean() {
        let (metadata, pipeline) = small_model();
        let other = another_member();
        assert_ne!(other, pipeline);
        let (_, line_metadata, line_pipeline) = line_model(false);
        let mut line_summary = member_summary(&line_metadata);
        line_summary.windows_per_label = metadata.training.windows_per_label.clone();
        let summaries = vec![member_summary(&metadata), member_summary(&metadata), line_summary];
        let metadata = metadata.with_ensemble(summaries);
        let others = [other.clone(), line_pipeline.clone()];
        let bytes = ensemble_to_bytes(&metadata, &pipeline, &others).unwrap();
        let loaded = from_bytes(&bytes).unwrap();
        assert_eq!(loaded.member_count(), 3);
        assert_eq!((&loaded.pipeline, &loaded.other_members[..]), (&pipeline, &others[..]));
        assert_eq!(loaded.to_bytes().unwrap(), bytes);
        let (spectra, _) = crate::classifier::pipeline_test_support::set(5, 77);
        let answers = |m: &Pipeline| -> Vec<Diagnosis> { spectra.iter().map(|s| m.predict(s).unwrap()).collect() };
        let batch = loaded.mean_answers(&[answers(&pipeline), answers(&other), answers(&line_pipeline)]);
        for (spectrum, from_batch) in spectra.iter().zip(&batch) {
            let expected: Vec<Vec<f64>> = [&pipeline, &other, &line_pipeline]
                .iter()
                .map(|m| m.predict_proba_features(&m.encoder().encode(spectrum).unwrap().features).unwrap())
                .collect();
            let p = loaded.member_probabilities(spectrum, None).unwrap();
            assert_eq!(p.members, expected);
            let first = pipeline.encoder().encode(spectrum).unwrap().features;
            assert_eq!(loaded.member_probabilities(spectrum, Some(&first)).unwrap(), p);
            for k in 0..p.mean.len() {
                let mean = expected.iter().map(|e| e[k]).sum::<f64>() / 3.0;
                assert!((p.mean[k] - mean).abs() < 1e-15);
                assert!((from_batch.score(pipeline.classes()[k]) - p.mean[k]).abs() < 1e-12);
            }
        }
        // One member: the mean is the member's probability, bit for bit.
        let single = ModelFile::single(small_model().0, pipeline.clone());
        for s in &spectra {
            let direct = pipeline.predict_proba_features(&pipeline.encoder().encode(s).unwrap().features).unwrap();
            assert_eq!(single.member_probabilities(s, None).unwrap().mean, direct);
        }

        let members_bytes = postcard::to_allocvec(&others.to_vec()).unwrap();
        let json = serde_json::to_vec(&metadata).unwrap();
        let payload = postcard::to_allocvec(&pipeline).unwrap();
        let lone = serde_json::to_vec(&small_model().0).unwrap();
        let miscounted = seal(FORMAT_VERSION, &lone, &payload, Some(&members_bytes));
        assert!(matches!(from_bytes(&miscounted), Err(ModelFileError::Inconsistent { field: "ensemble.members", .. })));
        assert!(matches!(
            from_bytes(&reseal(&json, &payload)),
            Err(ModelFileError::Inconsistent { field: "ensemble.members", .. })
        ));
        // The line member where the metadata lists a band member: refused.
        let swapped = postcard::to_allocvec(&vec![line_pipeline.clone(), other.clone()]).unwrap();
        let mixed = seal(FORMAT_VERSION, &json, &payload, Some(&swapped));
        assert!(matches!(
            from_bytes(&mixed),
            Err(ModelFileError::Inconsistent { field: "ensemble.members.encoder", .. })
        ));
        assert!(ensemble_to_bytes(&line_metadata, &pipeline, &[]).is_err());
        let as_v3 = sealed_as_version(3, &json, &payload);
        assert!(matches!(from_bytes(&as_v3), Err(ModelFileError::Inconsistent { field: "ensemble.members", .. })));
        let garbage = seal(FORMAT_VERSION, &json, &payload, Some(&[2, 0xff]));
        assert!(matches!(from_bytes(&garbage), Err(ModelFileError::Payload { .. })));
    }

    #[test]
    fn metadata_that_disagrees_with_the_payload_is_refused() {
        let (metadata, pipeline) = small_model();
        let payload = postcard::to_allocvec(&pipeline).unwrap();
        let mut wrong_classes = metadata.clone();
        wrong_classes.classes.pop();
        let mut wrong_encoder = metadata.clone();
        wrong_encoder.encoder = BandParams::new(0.3, 49, 0.0).into();
        let mut wrong_svm = metadata.clone();
        wrong_svm.svm.kernel = SvmKernel::Rbf { gamma: 0.1 };
        let mut wrong_counts = metadata.clone();
        wrong_counts.training.windows_per_label.insert(FaultLabel::Ball, 3);
        wrong_counts.training.windows_per_label.remove(&FaultLabel::Healthy);
        for (m, field) in [
            (wrong_classes, "classes"),
            (wrong_encoder, "encoder"),
            (wrong_svm, "svm"),
            (wrong_counts, "training.windows_per_label"),
        ] {
            let bytes = reseal(&serde_json::to_vec(&m).unwrap(), &payload);
            match from_bytes(&bytes) {
                Err(ModelFileError::Inconsistent { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
            assert!(to_bytes(&m, &pipeline).is_err(), "{field}: writing must refuse too");
        }
        let mut bad_time = serde_json::to_value(&metadata).unwrap();
        bad_time["created_at"] = serde_json::Value::String("yesterday".to_string());
        let bytes = reseal(&serde_json::to_vec(&bad_time).unwrap(), &payload);
        assert!(matches!(from_bytes(&bytes), Err(ModelFileError::Metadata { .. })));
        let json = serde_json::to_vec(&metadata).unwrap();
        let bytes = reseal(&json, &payload[..payload.len() - 3]);
        assert!(matches!(from_bytes(&bytes), Err(ModelFileError::Payload { .. })));
        assert!(pipeline.svm().n_features() == 50);
    }

    /// `created_at` reads RFC 3339 timestamps and writes them back as they were written (UTC, whole seconds); text
    /// that is not a timestamp with an offset is refused as metadata.
    #[test]
    fn timestamps_are_parsed() {
        let (metadata, pipeline) = small_model();
        let payload = postcard::to_allocvec(&pipeline).unwrap();
        let with_created_at = |text: &str| {
            let mut json: serde_json::Value = serde_json::to_value(&metadata).unwrap();
            json["created_at"] = serde_json::Value::String(text.to_string());
            from_bytes(&reseal(&serde_json::to_vec(&json).unwrap(), &payload))
        };
        for (good, as_utc) in [
            ("2026-12-13T09:30:00Z", "2026-12-13T09:30:00Z"),
            ("2026-12-13T09:30:00.123+01:00", "2026-12-13T08:30:00.123Z"),
            ("1999-01-31t23:59:60z", "1999-01-31T23:59:59Z"),
            ("2024-02-29T00:00:00Z", "2024-02-29T00:00:00Z"),
        ] {
            let loaded = with_created_at(good).unwrap_or_else(|e| panic!("{good}: {e}"));
            assert_eq!(loaded.metadata.created_at.to_string(), as_utc, "{good}");
        }
        for bad in [
            "",
            "yesterday",
            "2026-12-13",
            "2026-13-13T09:30:00Z",
            "2026-02-29T00:00:00Z",
            "2026-04-31T00:00:00Z",
            "2026-12-13T09:30:00",
            "2026-12-13T09:30:00.Z",
        ] {
            match with_created_at(bad) {
                Err(ModelFileError::Metadata { reason }) => assert!(reason.contains("created_at"), "{bad}: {reason}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    /// The training ranges are read as speeds and rates, low end first, and written back in rpm and Hz as read.
    #[test]
    fn training_ranges_are_parsed_into_speeds_and_rates() {
        let (metadata, pipeline) = small_model();
        let json = serde_json::to_value(&metadata).unwrap();
        assert_eq!(json["training"]["shaft_speed_rpm_range"], serde_json::json!([1730.0, 1797.0]));
        assert_eq!(json["training"]["sample_rate_hz_range"], serde_json::json!([12000.0, 12000.0]));
        assert_eq!(metadata.training.shaft_speed_rpm_range.rpm(), [1730.0, 1797.0]);
        let payload = postcard::to_allocvec(&pipeline).unwrap();
        for (field, range) in [
            ("shaft_speed_rpm_range", serde_json::json!([1797.0, 1730.0])),
            ("shaft_speed_rpm_range", serde_json::json!([-1.0, 1730.0])),
            ("sample_rate_hz_range", serde_json::json!([0.0, 12000.0])),
            ("sample_rate_hz_range", serde_json::json!([12000.0])),
        ] {
            let mut bad = json.clone();
            bad["training"][field] = range.clone();
            let result = from_bytes(&reseal(&serde_json::to_vec(&bad).unwrap(), &payload));
            assert!(matches!(result, Err(ModelFileError::Metadata { .. })), "{field} {range}: {result:?}");
        }
        let speeds = [1797.0, 1730.0, 1772.0].map(rpm);
        assert_eq!(TrainingRange::spanning(speeds).unwrap().rpm(), [1730.0, 1797.0]);
        assert_eq!(TrainingRange::<ShaftSpeed>::spanning([]), None);
        assert_eq!(TrainingRange::new(rpm(2.0), rpm(1.0)), Err(InvertedRange { low: 2.0, high: 1.0 }));
    }

    /// A small fitted line-encoder model (2 harmonics) for the CWRU drive end, with the spectra it was fitted on.
    fn line_model(shaft_lines: bool) -> (Vec<crate::dsp::EnvelopeSpectrum>, ModelMetadata, Pipeline) {
        let (spectra, labels) = crate::classifier::pipeline_test_support::set(3, 4);
        let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
        let encoder = crate::features::LineParams::new(orders, 2, 0.03, 1.0).shaft_lines(shaft_lines).check().unwrap();
        let svm = crate::classifier::SvmParams::default().check().unwrap();
        let pipeline = Pipeline::fit(encoder, &svm, &spectra, &labels).unwrap();
        let (base, _) = small_model();
        let metadata = ModelMetadata::new(
            &pipeline,
            base.bearing,
            "CWRU drive end",
            base.training,
            base.cross_validation,
            timestamp("2026-12-13T09:30:00Z"),
        );
        (spectra, metadata, pipeline)
    }

    #[test]
    fn a_line_encoder_model_with_its_demodulation_band_round_trips() {
        let (spectra, metadata, pipeline) = line_model(true);
        let band = BandSelection::Auto(crate::dsp::KurtogramParams::new(5));
        let metadata = metadata.with_demodulation(band);
        let loaded = from_bytes(&to_bytes(&metadata, &pipeline).unwrap()).unwrap();
        assert_eq!(loaded.metadata, metadata);
        assert_eq!(loaded.metadata.demodulation, band);
        assert_eq!(loaded.pipeline, pipeline);
        assert_eq!(loaded.metadata.encoder.kind(), crate::features::EncoderKind::Lines);
        for (i, s) in spectra.iter().enumerate() {
            assert_eq!(loaded.pipeline.predict(s).unwrap(), pipeline.predict(s).unwrap(), "spectrum {i}");
        }
    }

    /// A line-encoder model as version 2 wrote it (no `shaft_lines` in metadata or payload) loads as one that
    /// reads the shaft lines, and one that leaves them out round-trips in the current version.
    #[test]
    fn a_version_2_line_model_loads_and_shaft_lines_round_trip() {
        let (_, metadata, pipeline) = line_model(false);
        assert_eq!(pipeline.encoder().n_features(), 10);
        let loaded = from_bytes(&to_bytes(&metadata, &pipeline).unwrap()).unwrap();
        assert_eq!((loaded.metadata, loaded.pipeline), (metadata, pipeline));

        let (spectra, metadata, pipeline) = line_model(true);
        let mut json: serde_json::Value = serde_json::to_value(&metadata).unwrap();
        let encoder = json.pointer_mut("/encoder").unwrap().as_object_mut().unwrap();
        assert_eq!(encoder.remove("shaft_lines"), Some(serde_json::Value::Bool(true)));
        let v2_payload = postcard::to_allocvec(&pipeline.to_v2().unwrap()).unwrap();
        let loaded = from_bytes(&sealed_as_version(2, &serde_json::to_vec(&json).unwrap(), &v2_payload)).unwrap();
        assert_eq!(loaded.pipeline, pipeline);
        assert_eq!(loaded.metadata, metadata);
        for (i, s) in spectra.iter().enumerate() {
            assert_eq!(loaded.pipeline.predict(s).unwrap(), pipeline.predict(s).unwrap(), "spectrum {i}");
        }
    }

    #[test]
    fn metadata_without_a_demodulation_band_reads_as_the_whole_band() {
        let (metadata, pipeline) = small_model();
        let mut json: serde_json::Value = serde_json::to_value(&metadata).unwrap();
        assert!(json.as_object_mut().unwrap().remove("demodulation").is_some());
        let bytes = reseal(&serde_json::to_vec(&json).unwrap(), &postcard::to_allocvec(&pipeline).unwrap());
        let loaded = from_bytes(&bytes).unwrap();
        assert_eq!(loaded.metadata.demodulation, BandSelection::WholeBand);
        assert_eq!(loaded.metadata, metadata);
    }

    #[test]
    fn a_version_1_file_with_a_band_encoder_still_loads() {
        let (metadata, pipeline) = small_model();
        let v1_payload = postcard::to_allocvec(&pipeline.to_v1().unwrap()).unwrap();
        let loaded = from_bytes(&sealed_as_version(1, &serde_json::to_vec(&metadata).unwrap(), &v1_payload)).unwrap();
        assert_eq!(loaded.pipeline, pipeline);
        assert_eq!(loaded.metadata, metadata);
        // A version-1 payload under the current version's header is refused rather than misread.
        let wrong = reseal(&serde_json::to_vec(&metadata).unwrap(), &v1_payload);
        assert!(matches!(from_bytes(&wrong), Err(ModelFileError::Payload { .. })));
    }
}
