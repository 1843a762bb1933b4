//! `POST /v1/diagnose` (JSON or binary f32) and `POST /v1/diagnose/files` (multipart batch).
//!
//! Both take a diagnosis turn ([`Permitted`]) before reading their body, decide each record's operating point by
//! the one rule of [`crate::formats::operating_point`], and refuse a window with too few shaft turns before any
//! arithmetic runs.
//!
//! What a caller sees beside the answer is parsed once for both routes ([`AnswerOptions`]): `include=spectrum`
//! (the evidence spectrum and line features) or `include=plot` (the picture as an SVG string), `window=N` (the
//! evidence of window N instead of the record's mean), `units` and `iso_group` (the severity). `POST /v1/diagnose`
//! with `Accept: image/svg+xml` answers the picture itself.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use axum::extract::multipart::Field;
use axum::extract::{FromRequestParts, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use tokio::io::AsyncWriteExt;
use tokio::sync::OwnedSemaphorePermit;

use super::error::{ApiError, ErrorCode, InternalErrors};
use super::extract::{
    caller_operating_point, check_samples, media_type, ApiBytes, ApiMultipart, ApiQuery, MediaType, Permitted,
};
use super::state::{AppState, UPLOADS_DIR, UPLOAD_PERMIT_BYTES};
use crate::diagnosis::{diagnose_with_speed, DiagnoseOptions, EvidenceScope, RecordDiagnosis, SpeedInput, SpeedSource};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::SpeedPrior;
use crate::formats::operating_point::{
    check_window, resolve_rate_and_speed, CallerOperatingPoint, OperatingPointError, StatedBy,
};
use crate::formats::{ReadLimits, ReadOptions};
use crate::machine::Machine;
use crate::model_store::ServedModel;
use crate::severity::{AccelerationUnit, IsoGroup, SeverityInputs};

/// Query parameters of `POST /v1/diagnose` (binary bodies carry every field here).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiagnoseQuery {
    pub sample_rate_hz: Option<f64>,
    pub shaft_speed_rpm: Option<f64>,
    pub shaft_speed_hz: Option<f64>,
    pub model: Option<String>,
    /// A machine's id: its default model, its sensor unit and group, and its operating point checked (see
    /// [`MachineWarning`]).
    pub machine: Option<String>,
    pub window_s: Option<f64>,
    pub include: Option<Include>,
    pub window: Option<usize>,
    pub units: Option<String>,
    pub iso_group: Option<String>,
    /// `LO:HI` in rpm: where to search the speed of a record sent without one.
    pub speed_range_rpm: Option<String>,
}

/// Query parameters of `POST /v1/diagnose/files` (the rest are form fields).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchQuery {
    pub include: Option<Include>,
    pub window: Option<usize>,
    pub units: Option<String>,
    pub iso_group: Option<String>,
    pub machine: Option<String>,
}

/// What an answer carries beside the diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Include {
    /// The evidence spectrum and line features (`evidence`).
    Spectrum,
    /// The picture of the evidence as an SVG document in a string (`plot`).
    Plot,
}

/// What a caller of either diagnose route asked to see, parsed from its query in one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnswerOptions {
    include: Option<Include>,
    window: Option<usize>,
    /// The record's unit and machine group; a request naming a machine fills what the query leaves out with
    /// `.or(...)` of the machine's.
    severity: SeverityInputs,
    /// The picture itself is the answer (`Accept: image/svg+xml`).
    svg: bool,
}

impl AnswerOptions {
    fn parse(
        include: Option<Include>,
        window: Option<usize>,
        units: Option<&str>,
        iso_group: Option<&str>,
    ) -> Result<Self, ApiError> {
        let unit = units
            .map(|u| u.parse::<AccelerationUnit>().map_err(|e| ApiError::invalid("units", e.to_string())))
            .transpose()?;
        let iso_group = iso_group
            .map(|g| g.parse::<IsoGroup>().map_err(|e| ApiError::invalid("iso_group", e.to_string())))
            .transpose()?;
        Ok(Self { include, window, severity: SeverityInputs::new(unit, iso_group), svg: false })
    }

    fn diagnose_options(&self, window_s: Option<f64>) -> DiagnoseOptions {
        let scope = self.window.map_or(EvidenceScope::Mean, EvidenceScope::Window);
        let evidence = (self.include.is_some() || self.svg).then_some(scope);
        DiagnoseOptions { window_s, evidence, severity: self.severity }
    }

    /// The JSON answer for `diagnosis`: with its picture (titled `title`) when asked for, and its evidence
    /// spectrum only when that was asked for.
    fn response(
        &self,
        title: &str,
        mut diagnosis: RecordDiagnosis,
        served: &Served,
        sample_rate: SampleRate,
    ) -> Result<DiagnosisResponse, ApiError> {
        let plot = match self.include {
            Some(Include::Plot) => {
                let svg = crate::plot::diagnosis_svg(title, &diagnosis).map_err(ApiError::internal)?;
                diagnosis.evidence = None;
                Some(svg)
            }
            _ => None,
        };
        let shaft = ShaftSpeed::from_rpm(diagnosis.shaft_speed_rpm).map_err(ApiError::internal)?;
        let machine_warnings =
            served.machine.as_ref().map(|m| machine_warnings(m, &served.model, sample_rate, shaft)).unwrap_or_default();
        Ok(DiagnosisResponse {
            diagnosis,
            plot,
            model: model_ref(&served.model),
            machine: served.machine.as_ref().map(|m| m.id().to_string()),
            machine_warnings,
        })
    }
}

/// Whether the caller prefers the picture: `image/svg+xml` named in `Accept` before any JSON type.
fn wants_svg(headers: &HeaderMap) -> bool {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else { return false };
    accept
        .split(',')
        .map(|range| range.split(';').next().unwrap_or("").trim().to_ascii_lowercase())
        .find(|range| range == "image/svg+xml" || range == "application/json")
        .is_some_and(|range| range == "image/svg+xml")
}

/// The JSON body of `POST /v1/diagnose`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiagnoseRequest {
    pub sample_rate_hz: f64,
    #[serde(default)]
    pub shaft_speed_rpm: Option<f64>,
    #[serde(default)]
    pub shaft_speed_hz: Option<f64>,
    pub acceleration: Vec<f64>,
    #[serde(default)]
    pub model: Option<String>,
    #[serde(default)]
    pub window_s: Option<f64>,
    /// `LO:HI` in rpm: where to search the speed when none is given.
    #[serde(default)]
    pub speed_range_rpm: Option<String>,
}

/// Which model answered.
#[derive(Debug, Serialize)]
pub struct ModelRef {
    pub id: String,
    pub spall_version: String,
    pub created_at: String,
}

/// The answer: the record's diagnosis and the model behind it.
#[derive(Debug, Serialize)]
pub struct DiagnosisResponse {
    #[serde(flatten)]
    pub diagnosis: RecordDiagnosis,
    /// The picture of the evidence, an SVG document (`include=plot`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plot: Option<String>,
    pub model: ModelRef,
    /// With `?machine=`: the machine, and how the record and the model differ from its description.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub machine: Option<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub machine_warnings: Vec<MachineWarning>,
}

/// How a record or the model differs from the machine a request names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MachineWarningCode {
    /// The record's speed is none of the machine's operating speeds (within 1 %).
    SpeedOutsideMachine,
    /// The record's rate differs from the machine's sensor rate (the record is analysed as any other, resampled to
    /// the model's rate).
    SampleRateDiffersFromMachine,
    /// The model was trained for another bearing than the machine's.
    BearingMismatch,
}

#[derive(Debug, Clone, Serialize)]
pub struct MachineWarning {
    pub code: MachineWarningCode,
    pub message: String,
}

/// The machine a request names, and the model it answers with: the request's `model`, else the machine's promoted
/// model, else the service's default.
fn machine_and_model(state: &AppState, machine: Option<&str>, model: Option<&str>) -> Result<Served, ApiError> {
    let Some(id) = machine else { return Ok(Served { machine: None, model: state.models.get(model)? }) };
    let id = super::machines::machine_id(id).map_err(|e| e.with_field("machine"))?;
    let view = state.machines.get(&id).map_err(|e| ApiError::from(e).with_field("machine"))?;
    let model = state.models.get(model.or(view.default_model.as_deref()))?;
    Ok(Served { machine: Some(view.machine), model })
}

/// The model a request is answered with, and the machine it named.
#[derive(Clone)]
struct Served {
    machine: Option<Machine>,
    model: Arc<ServedModel>,
}

impl AnswerOptions {
    /// The machine's sensor unit and group fill what the request's query left out.
    fn for_machine(mut self, machine: Option<&Machine>) -> Self {
        if let Some(m) = machine {
            self.severity = self.severity.or(SeverityInputs::new(m.params().sensor_unit, m.params().iso_group));
        }
        self
    }
}

/// The warnings of a record received at `sample_rate` and diagnosed at `shaft` by `model` for `machine`.
fn machine_warnings(
    machine: &Machine,
    model: &ServedModel,
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
) -> Vec<MachineWarning> {
    use crate::formats::operating_point::{RATE_TOLERANCE, RPM_TOLERANCE};
    let mut warnings = Vec::new();
    let id = machine.id();
    if !machine.speeds().contains(shaft, RPM_TOLERANCE) {
        warnings.push(MachineWarning {
            code: MachineWarningCode::SpeedOutsideMachine,
            message: format!("{:.1} rpm is none of machine {id}'s operating speeds", shaft.rpm()),
        });
    }
    let (rate, machine_rate) = (sample_rate.hz(), machine.sample_rate().hz());
    if (rate - machine_rate).abs() > RATE_TOLERANCE * machine_rate {
        warnings.push(MachineWarning {
            code: MachineWarningCode::SampleRateDiffersFromMachine,
            message: format!("the record's {rate} Hz differs from machine {id}'s sensor rate {machine_rate} Hz"),
        });
    }
    if crate::diagnosis::bearings_differ(&model.model.metadata.bearing, &machine.bearing()) {
        warnings.push(MachineWarning {
            code: MachineWarningCode::BearingMismatch,
            message: format!("model {} was trained for another bearing than machine {id}'s", model.id),
        });
    }
    warnings
}

fn model_ref(model: &ServedModel) -> ModelRef {
    ModelRef {
        id: model.id.clone(),
        spall_version: model.model.metadata.spall_version.clone(),
        created_at: model.model.metadata.created_at.to_string(),
    }
}

/// The media type of a record body, checked before a diagnosis turn is waited for.
#[derive(Debug)]
pub struct RecordMedia(MediaType);

impl<S: Send + Sync> FromRequestParts<S> for RecordMedia {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        Ok(Self(media_type(&parts.headers, &[MediaType::Json, MediaType::OctetStream], None)?))
    }
}

/// The multipart media type of a batch, checked before a diagnosis turn is waited for.
#[derive(Debug)]
pub struct BatchMedia;

impl<S: Send + Sync> FromRequestParts<S> for BatchMedia {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        media_type(&parts.headers, &[MediaType::Multipart], None).map(|_| Self)
    }
}

/// One record to diagnose, with everything its request said.
struct RecordInput {
    samples: Vec<f64>,
    caller: CallerOperatingPoint,
    model: Option<String>,
    window_s: Option<f64>,
    speed_range: Option<SpeedPrior>,
}

/// `LO:HI` in rpm, the range a speed is searched in.
fn parse_speed_range(text: Option<&str>) -> Result<Option<SpeedPrior>, ApiError> {
    let Some(text) = text else { return Ok(None) };
    let invalid = |why: String| ApiError::invalid("speed_range_rpm", format!("speed_range_rpm '{text}': {why}"));
    let (low, high) = text.split_once(':').ok_or_else(|| invalid("expected LO:HI in rpm, e.g. 1500:2000".into()))?;
    let number = |s: &str| s.trim().parse::<f64>().map_err(|_| invalid(format!("'{s}' is not a number")));
    SpeedPrior::from_rpm(number(low)?, number(high)?).map(Some).map_err(|e| invalid(e.to_string()))
}

/// The record's rate and its speed: the file's, else the caller's (checked against the window), else none, to be
/// estimated within `range`.
fn record_speed(
    file: (Option<SampleRate>, Option<ShaftSpeed>),
    caller: &CallerOperatingPoint,
    range: Option<SpeedPrior>,
    window_s: f64,
) -> Result<(SampleRate, SpeedInput), OperatingPointError> {
    let (rate, stated) = resolve_rate_and_speed(file.0, file.1, caller, window_s)?;
    let stated = stated.map(|(op, by)| (op.shaft, speed_source(by)));
    Ok((rate, SpeedInput { stated, range }))
}

/// Where a stated speed came from, in the answer's words.
pub(crate) fn speed_source(by: StatedBy) -> SpeedSource {
    match by {
        StatedBy::File => SpeedSource::File,
        StatedBy::Caller => SpeedSource::Given,
    }
}

/// `POST /v1/diagnose`.
pub async fn diagnose_record(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<DiagnoseQuery>,
    headers: HeaderMap,
    RecordMedia(media): RecordMedia,
    body: Permitted<ApiBytes>,
) -> Result<Response, ApiError> {
    let Permitted { permit, inner: ApiBytes(body) } = body;
    let max_samples = state.config.max_samples;
    let mut answer =
        AnswerOptions::parse(query.include, query.window, query.units.as_deref(), query.iso_group.as_deref())?;
    answer.svg = wants_svg(&headers);
    let input = match media {
        MediaType::Json => {
            if query.sample_rate_hz.is_some() || query.shaft_speed_rpm.is_some() || query.shaft_speed_hz.is_some() {
                return Err(ApiError::malformed(
                    "with a JSON body, give sample_rate_hz and the shaft speed in the body, not the query",
                ));
            }
            let request = state.run_cpu(move || parse_json_request(&body)).await??;
            let (caller, _) =
                caller_operating_point(Some(request.sample_rate_hz), request.shaft_speed_rpm, request.shaft_speed_hz)?;
            let range = request.speed_range_rpm.as_deref().or(query.speed_range_rpm.as_deref());
            RecordInput {
                samples: request.acceleration,
                caller,
                model: request.model.or(query.model),
                window_s: request.window_s.or(query.window_s),
                speed_range: parse_speed_range(range)?,
            }
        }
        _ => {
            let samples = binary_samples(&body, max_samples)?;
            let (caller, _) =
                caller_operating_point(query.sample_rate_hz, query.shaft_speed_rpm, query.shaft_speed_hz)?;
            let speed_range = parse_speed_range(query.speed_range_rpm.as_deref())?;
            RecordInput { samples, caller, model: query.model, window_s: query.window_s, speed_range }
        }
    };
    check_samples(&input.samples, max_samples)?;
    let served = machine_and_model(&state, query.machine.as_deref(), input.model.as_deref())?;
    let answer = answer.for_machine(served.machine.as_ref());
    let window_s = input.window_s.unwrap_or(served.model.model.metadata.training.window_s);
    let (sample_rate, speed) = record_speed((None, None), &input.caller, input.speed_range, window_s)?;
    let options = answer.diagnose_options(input.window_s);
    let samples = input.samples;
    let answered = state
        .run_cpu(move || -> Result<RecordAnswer, ApiError> {
            let diagnosis = diagnose_with_speed(&served.model.model, &samples, sample_rate, speed, options)?;
            if answer.svg {
                let svg = crate::plot::diagnosis_svg(RECORD_TITLE, &diagnosis).map_err(ApiError::internal)?;
                return Ok(RecordAnswer::Svg(diagnosis.label, svg));
            }
            Ok(RecordAnswer::Json(Box::new(answer.response(RECORD_TITLE, diagnosis, &served, sample_rate)?)))
        })
        .await??;
    drop(permit);
    Ok(match answered {
        RecordAnswer::Svg(label, svg) => {
            state.metrics.record_diagnosis(label.as_str());
            let mut response = svg.into_response();
            response.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("image/svg+xml"));
            response
        }
        RecordAnswer::Json(response) => {
            state.metrics.record_diagnosis(response.diagnosis.label.as_str());
            Json(response).into_response()
        }
    })
}

/// The title of the picture of a record sent in a request's body (it carries no file name).
const RECORD_TITLE: &str = "record";

/// A record's answer as the caller asked for it.
enum RecordAnswer {
    Svg(crate::domain::FaultLabel, String),
    Json(Box<DiagnosisResponse>),
}

fn binary_samples(body: &[u8], max_samples: usize) -> Result<Vec<f64>, ApiError> {
    if !body.len().is_multiple_of(4) {
        return Err(ApiError::malformed(format!(
            "a binary body is little-endian f32 samples: its length {} is not a multiple of 4 bytes",
            body.len()
        )));
    }
    if body.len() / 4 > max_samples {
        return Err(ApiError::too_large(format!(
            "the record has {} samples, more than the {max_samples} allowed (SPALL_MAX_SAMPLES)",
            body.len() / 4
        ))
        .with_field("acceleration"));
    }
    Ok(body.chunks_exact(4).map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))).collect())
}

fn parse_json_request(body: &[u8]) -> Result<DiagnoseRequest, ApiError> {
    serde_json::from_slice::<DiagnoseRequest>(body).map_err(|e| match e.classify() {
        serde_json::error::Category::Data => {
            let field = ["sample_rate_hz", "shaft_speed_rpm", "shaft_speed_hz", "acceleration", "model", "window_s"]
                .into_iter()
                .find(|f| e.to_string().contains(f))
                .unwrap_or("body");
            ApiError::invalid(field, format!("the JSON body does not fit the request schema: {e}"))
        }
        _ => ApiError::malformed(format!("the body is not valid JSON: {e}")),
    })
}

/// One entry of a batch answer.
#[derive(Debug, Serialize)]
pub struct BatchEntry {
    pub index: usize,
    pub file: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<DiagnosisResponse>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<BatchError>,
}

#[derive(Debug, Serialize)]
pub struct BatchError {
    pub code: ErrorCode,
    pub message: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl From<ApiError> for BatchError {
    fn from(e: ApiError) -> Self {
        BatchError { code: e.code, message: e.message, field: e.field }
    }
}

#[derive(Debug, Serialize)]
pub struct BatchResult {
    pub results: Vec<BatchEntry>,
}

/// A file part streamed to the scratch folder; removed when dropped.
struct Upload {
    name: String,
    file: tempfile::TempPath,
}

/// A batch as uploaded: its files (with the scratch space they hold) and its form fields.
#[derive(Default)]
struct Batch {
    uploads: Vec<Upload>,
    reserved: Vec<OwnedSemaphorePermit>,
    fields: BatchFields,
}

#[derive(Debug, Default, Clone)]
struct BatchFields {
    shaft_speed_rpm: Option<f64>,
    sample_rate_hz: Option<f64>,
    channel: Option<String>,
    model: Option<String>,
    window_s: Option<f64>,
    speed_range_rpm: Option<String>,
}

fn number_field(name: &str, text: &str) -> Result<f64, ApiError> {
    text.trim()
        .parse::<f64>()
        .map_err(|_| ApiError::invalid(name, format!("form field {name} '{text}' is not a number")))
}

/// `POST /v1/diagnose/files`.
pub async fn diagnose_files(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<BatchQuery>,
    _: BatchMedia,
    multipart: Permitted<ApiMultipart>,
) -> Result<Response, ApiError> {
    let Permitted { permit, inner: ApiMultipart(multipart) } = multipart;
    let answer = AnswerOptions::parse(query.include, query.window, query.units.as_deref(), query.iso_group.as_deref())?;
    let batch = read_batch(&state, multipart).await?;
    if batch.uploads.is_empty() {
        return Err(ApiError::invalid("file", "the batch has no file parts"));
    }
    let (caller, given) = caller_operating_point(batch.fields.sample_rate_hz, batch.fields.shaft_speed_rpm, None)?;
    let served = machine_and_model(&state, query.machine.as_deref(), batch.fields.model.as_deref())?;
    let answer = answer.for_machine(served.machine.as_ref());
    if let Some((shaft, unit)) = given.shaft {
        // A form speed too slow for the window is wrong for every file (one stating its own speed would disagree).
        check_window(shaft, unit, batch.fields.window_s.unwrap_or(served.model.model.metadata.training.window_s))?;
    }
    let job = BatchJob { served, caller, fields: batch.fields.clone(), max_samples: state.config.max_samples, answer };
    let files: Vec<(String, PathBuf)> = batch.uploads.iter().map(|u| (u.name.clone(), u.file.to_path_buf())).collect();
    let (entries, internal) = state.run_cpu(move || job.run(&files)).await?;
    drop(permit);
    for entry in &entries {
        if let Some(d) = &entry.diagnosis {
            state.metrics.record_diagnosis(d.diagnosis.label.as_str());
        }
    }
    drop(batch);
    let mut response = Json(BatchResult { results: entries }).into_response();
    if !internal.is_empty() {
        response.extensions_mut().insert(InternalErrors(internal));
    }
    Ok(response)
}

/// Stream the batch's file parts to scratch files and collect its form fields.
async fn read_batch(state: &AppState, mut multipart: axum::extract::Multipart) -> Result<Batch, ApiError> {
    let scratch = state.config.data_dir.join(UPLOADS_DIR);
    tokio::fs::create_dir_all(&scratch).await.map_err(ApiError::internal)?;
    let mut batch = Batch::default();
    while let Some(field) = multipart.next_field().await? {
        let name = field.name().unwrap_or("").to_string();
        if let Some(file_name) = field.file_name().map(str::to_string).or_else(|| (name == "file").then(String::new)) {
            if batch.uploads.len() >= state.config.max_files_per_batch {
                return Err(ApiError::too_large(format!(
                    "the batch has more than {} files (SPALL_MAX_FILES)",
                    state.config.max_files_per_batch
                ))
                .with_field("file")
                .closing());
            }
            let label = if file_name.is_empty() { format!("file-{}", batch.uploads.len()) } else { file_name };
            let (upload, permit) = stream_to_scratch(state, &scratch, label, field).await?;
            batch.reserved.push(permit);
            batch.uploads.push(upload);
            continue;
        }
        let text = field.text().await?;
        let fields = &mut batch.fields;
        match name.as_str() {
            "shaft_speed_rpm" => fields.shaft_speed_rpm = Some(number_field(&name, &text)?),
            "sample_rate_hz" => fields.sample_rate_hz = Some(number_field(&name, &text)?),
            "window_s" => fields.window_s = Some(number_field(&name, &text)?),
            "channel" => fields.channel = Some(text.trim().to_string()).filter(|c| !c.is_empty()),
            "model" => fields.model = Some(text.trim().to_string()).filter(|c| !c.is_empty()),
            "speed_range_rpm" => fields.speed_range_rpm = Some(text.trim().to_string()).filter(|c| !c.is_empty()),
            other => {
                return Err(ApiError::invalid(
                    other,
                    format!(
                        "unknown form field '{other}': expected file, shaft_speed_rpm, sample_rate_hz, channel, model, window_s"
                    ),
                ))
            }
        }
    }
    Ok(batch)
}

/// Stream one file part to a scratch file, reserving scratch space before each write so concurrent batches share
/// a bounded disk budget. A file bigger than the whole budget can never fit: 413, not 503.
async fn stream_to_scratch(
    state: &AppState,
    scratch: &Path,
    name: String,
    mut field: Field<'_>,
) -> Result<(Upload, OwnedSemaphorePermit), ApiError> {
    let tmp =
        tempfile::Builder::new().prefix("upload-").tempfile_in(scratch).map_err(ApiError::internal)?.into_temp_path();
    let mut file = tokio::fs::File::create(&tmp).await.map_err(ApiError::internal)?;
    let mut bytes: u64 = 0;
    let mut held: Option<OwnedSemaphorePermit> = None;
    while let Some(chunk) = field.chunk().await? {
        bytes += chunk.len() as u64;
        let needed = u32::try_from(bytes.div_ceil(UPLOAD_PERMIT_BYTES)).unwrap_or(u32::MAX);
        if needed > state.upload_permits_total {
            return Err(ApiError::too_large(format!(
                "file {name} is bigger than the whole upload scratch space of {} bytes (SPALL_UPLOAD_SPACE_BYTES)",
                state.config.upload_space_bytes
            ))
            .with_field("file")
            .closing());
        }
        let have = held.as_ref().map_or(0, |p| u32::try_from(p.num_permits()).unwrap_or(u32::MAX));
        if needed > have {
            let more = Arc::clone(&state.upload_space).try_acquire_many_owned(needed - have).map_err(|_| {
                ApiError::unavailable("the upload scratch space is full (SPALL_UPLOAD_SPACE_BYTES); retry shortly", 5)
                    .closing()
            })?;
            match held.as_mut() {
                Some(p) => p.merge(more),
                None => held = Some(more),
            }
        }
        file.write_all(&chunk).await.map_err(ApiError::internal)?;
    }
    file.flush().await.map_err(ApiError::internal)?;
    let permit = match held {
        Some(p) => p,
        None => Arc::clone(&state.upload_space).try_acquire_many_owned(0).map_err(ApiError::internal)?,
    };
    Ok((Upload { name, file: tmp }, permit))
}

/// What every file of a batch is diagnosed with.
struct BatchJob {
    served: Served,
    caller: CallerOperatingPoint,
    fields: BatchFields,
    max_samples: usize,
    answer: AnswerOptions,
}

impl BatchJob {
    /// Diagnose the files in parallel (on the pool this runs on); one entry per file, in upload order, and the
    /// details of internal errors for the log.
    fn run(&self, files: &[(String, PathBuf)]) -> (Vec<BatchEntry>, Vec<String>) {
        use rayon::prelude::*;
        let outcomes: Vec<(BatchEntry, Option<String>)> = files
            .par_iter()
            .enumerate()
            .map(|(index, (name, path))| match self.diagnose_file(path, name) {
                Ok(response) => {
                    let diagnosis = Some(response);
                    (BatchEntry { index, file: name.to_string(), diagnosis, error: None }, None)
                }
                Err(e) => {
                    let detail = e.internal_detail().map(|d| format!("{name}: {d}"));
                    (BatchEntry { index, file: name.to_string(), diagnosis: None, error: Some(e.into()) }, detail)
                }
            })
            .collect();
        outcomes.into_iter().fold((Vec::new(), Vec::new()), |(mut entries, mut details), (entry, detail)| {
            entries.push(entry);
            details.extend(detail);
            (entries, details)
        })
    }

    fn diagnose_file(&self, path: &Path, name: &str) -> Result<DiagnosisResponse, ApiError> {
        let limits = ReadLimits { max_samples: self.max_samples, ..ReadLimits::default() };
        let bytes = crate::formats::read_file_bytes(path, &limits)?;
        let opts = ReadOptions { channel: self.fields.channel.clone(), limits };
        let recording = crate::formats::read_recording_bytes(name, &bytes, &opts)?;
        let window_s = self.fields.window_s.unwrap_or(self.served.model.model.metadata.training.window_s);
        let range = parse_speed_range(self.fields.speed_range_rpm.as_deref())?;
        let file = (recording.sample_rate, recording.shaft_speed);
        let (sample_rate, speed) = record_speed(file, &self.caller, range, window_s).map_err(|err| {
            let missing = matches!(err, OperatingPointError::Missing { .. });
            let mut api = ApiError::from(err);
            api.message = if missing {
                format!("{name}: {} (the file does not carry it; send it as a form field)", api.message)
            } else {
                format!("{name}: {}", api.message)
            };
            api
        })?;
        check_samples(&recording.samples, self.max_samples)?;
        let model = &self.served.model.model;
        let options = self.answer.diagnose_options(self.fields.window_s);
        let diagnosis = diagnose_with_speed(model, &recording.samples, sample_rate, speed, options)?;
        self.answer.response(name, diagnosis, &self.served, sample_rate)
    }
}
