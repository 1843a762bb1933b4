//! `POST /v1/admin/training-sets`, `GET /v1/jobs`, `GET /v1/jobs/{id}`, `DELETE /v1/jobs/{id}`.

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use super::AppState;
use crate::dataset::DatasetError;
use crate::jobs::{JobError, JobRecord, TrainingSetRequest, TRAINING_SET_JOB};

#[derive(Debug, Serialize)]
pub struct JobList {
    pub jobs: Vec<JobRecord>,
}

fn job_error(err: JobError) -> ApiError {
    match err {
        JobError::QueueFull { .. } => ApiError::too_many(format!("{err}; retry later"), 30),
        JobError::NotFound { .. } => ApiError::not_found(err.to_string()),
        JobError::AlreadyFinished { .. } => ApiError::conflict(err.to_string()),
        JobError::Store { .. } | JobError::BadRecord { .. } => ApiError::internal(err),
    }
}

pub async fn start_training_set(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let mime = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("");
    if !mime.trim().to_ascii_lowercase().starts_with("application/json") {
        return Err(ApiError::unsupported_media("send the training-set request as application/json"));
    }
    let body = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(e.body_text())
        } else {
            ApiError::malformed(e.body_text())
        }
    })?;
    let value: serde_json::Value =
        serde_json::from_slice(&body).map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    let request: TrainingSetRequest = serde_json::from_value(value.clone())
        .map_err(|e| ApiError::invalid("body", format!("the request does not fit the schema: {e}")))?;
    request.resolve_spec().map_err(|e| match &e {
        DatasetError::Field { field, .. } => ApiError::invalid(format!("spec.{field}"), e.to_string()),
        DatasetError::UnknownPreset { .. } => ApiError::invalid("preset", e.to_string()),
        _ => ApiError::invalid("spec", e.to_string()),
    })?;
    let jobs = state.jobs.clone();
    let record = jobs.submit(TRAINING_SET_JOB, value).map_err(job_error)?;
    let location = format!("/v1/jobs/{}", record.id);
    let mut response = (StatusCode::ACCEPTED, Json(record)).into_response();
    if let Ok(value) = HeaderValue::from_str(&location) {
        response.headers_mut().insert(header::LOCATION, value);
    }
    Ok(response)
}

pub async fn list_jobs(State(state): State<AppState>) -> Json<JobList> {
    Json(JobList { jobs: state.jobs.list() })
}

pub async fn get_job(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<JobRecord>, ApiError> {
    state.jobs.get(&id).map(Json).ok_or_else(|| ApiError::not_found(format!("no job with id '{id}'")))
}

pub async fn cancel_job(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<JobRecord>, ApiError> {
    state.jobs.cancel(&id).map(Json).map_err(job_error)
}
