//! `GET /v1/models`, `GET /v1/models/{id}` (JSON, or the model file with `Accept: application/octet-stream`),
//! `GET /v1/models/{id}/file`, `PUT` and `DELETE /v1/admin/models/{id}`.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::error::ApiError;
use super::extract::{media_type, ApiBytes, ApiPath, ApiQuery, MediaType};
use super::state::AppState;
use crate::model_store::{check_id, ModelSummary};

#[derive(Debug, Serialize)]
pub struct ModelList {
    pub default: Option<String>,
    pub models: Vec<ModelSummary>,
}

pub async fn list_models(State(state): State<AppState>) -> Json<ModelList> {
    Json(ModelList { default: state.models.default_id(), models: state.models.list() })
}

/// Whether the client asks for the file rather than its description: `application/octet-stream` is acceptable
/// and JSON is not preferred over it (no `Accept`, or JSON first, answers JSON).
fn wants_file(headers: &HeaderMap) -> bool {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else { return false };
    for item in accept.split(',') {
        let essence = item.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
        match essence.as_str() {
            "application/octet-stream" => return true,
            "application/json" | "application/*" | "*/*" => return false,
            _ => {}
        }
    }
    false
}

pub async fn get_model(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    if wants_file(&headers) {
        return model_file(state, id).await;
    }
    check_id(&id)?;
    let model = state.models.get(Some(&id))?;
    Ok(Json(state.models.summary(&model)).into_response())
}

/// `GET /v1/models/{id}/file`: the `.spall` file of a loaded model, as it is served.
pub async fn get_model_file(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    model_file(state, id).await
}

async fn model_file(state: AppState, id: String) -> Result<Response, ApiError> {
    check_id(&id)?;
    let model = state.models.get(Some(&id))?;
    // Written from the loaded model, so the file is the one answering diagnoses even if the folder changed since.
    let served = Arc::clone(&model);
    let bytes = state
        .run_cpu(move || {
            let m = &served.model;
            crate::model_file::ensemble_to_bytes(&m.metadata, &m.pipeline, &m.other_members)
        })
        .await?
        .map_err(ApiError::internal)?;
    let disposition = format!("attachment; filename=\"{id}.spall\"");
    let mut response = bytes.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/octet-stream"));
    if let Ok(value) = HeaderValue::from_str(&disposition) {
        headers.insert(header::CONTENT_DISPOSITION, value);
    }
    Ok(response)
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PutQuery {
    #[serde(default)]
    pub default: Option<bool>,
}

pub async fn put_model(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<PutQuery>,
    headers: axum::http::HeaderMap,
    ApiBytes(body): ApiBytes,
) -> Result<Response, ApiError> {
    check_id(&id)?;
    media_type(&headers, &[MediaType::OctetStream], Some(MediaType::OctetStream))?;
    let make_default = query.default.unwrap_or(false);
    let store = Arc::clone(&state.models);
    match state.run_cpu(move || store.install(&id, &body, make_default)).await? {
        Ok((summary, created)) => {
            state.metrics.record_model_swap();
            let status = if created { StatusCode::CREATED } else { StatusCode::OK };
            Ok((status, Json(summary)).into_response())
        }
        Err(err) => {
            state.metrics.record_model_rejected();
            Err(err.into())
        }
    }
}

pub async fn delete_model(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<StatusCode, ApiError> {
    let store = Arc::clone(&state.models);
    // Renaming the file aside syncs the folder: off the runtime's threads.
    state.run_blocking(move || store.unload(&id)).await??;
    state.metrics.record_model_swap();
    Ok(StatusCode::NO_CONTENT)
}
