//! `POST /v1/admin/training-sets`, `GET /v1/jobs`, `GET /v1/jobs/{id}`, `DELETE /v1/jobs/{id}`.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use super::extract::{media_type, ApiBytes, ApiPath, MediaType};
use super::state::AppState;
use crate::jobs::training_set::{TrainingSetRequest, TRAINING_SET_JOB};
use crate::jobs::JobRecord;

#[derive(Debug, Serialize)]
pub struct JobList {
    pub jobs: Vec<JobRecord>,
}

pub async fn start_training_set(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiBytes(body): ApiBytes,
) -> Result<Response, ApiError> {
    media_type(&headers, &[MediaType::Json], None)?;
    let value: serde_json::Value =
        serde_json::from_slice(&body).map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    // Checked here, so a bad request is refused at once instead of failing later as a job.
    let checked = state.run_cpu({
        let (value, machines) = (value.clone(), Arc::clone(&state.machines));
        move || TrainingSetRequest::from_json(value).and_then(|r| r.check(&machines))
    });
    checked.await??;
    submit(&state, TRAINING_SET_JOB, value).await
}

/// Submit a checked job request: 202 with the record and its `Location`, once the record is on disk.
pub async fn submit(state: &AppState, kind: &'static str, request: serde_json::Value) -> Result<Response, ApiError> {
    let jobs = state.jobs.clone();
    let record = state.run_blocking(move || jobs.submit(kind, request)).await??;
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

pub async fn get_job(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Json<JobRecord>, ApiError> {
    state.jobs.get(&id).map(Json).ok_or_else(|| ApiError::not_found(format!("no job with id '{id}'")))
}

pub async fn cancel_job(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<JobRecord>, ApiError> {
    let jobs = state.jobs.clone();
    // Cancelling a queued job returns once that is on disk.
    Ok(Json(state.run_blocking(move || jobs.cancel(&id)).await??))
}
