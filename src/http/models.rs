//! `GET /v1/models`, `GET /v1/models/{id}`, `PUT` and `DELETE /v1/admin/models/{id}`.

use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::diagnose::store_error;
use super::error::ApiError;
use super::AppState;
use crate::model_store::{check_id, ModelSummary};

#[derive(Debug, Serialize)]
pub struct ModelList {
    pub default: Option<String>,
    pub models: Vec<ModelSummary>,
}

pub async fn list_models(State(state): State<AppState>) -> Json<ModelList> {
    Json(ModelList { default: state.models.default_id(), models: state.models.list() })
}

pub async fn get_model(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<ModelSummary>, ApiError> {
    check_id(&id).map_err(store_error)?;
    let model = state.models.get(Some(&id)).map_err(store_error)?;
    Ok(Json(state.models.summary(&model)))
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PutQuery {
    #[serde(default)]
    pub default: Option<bool>,
}

pub async fn put_model(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<PutQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::malformed(format!("bad query string: {}", e.body_text())))?;
    check_id(&id).map_err(store_error)?;
    let mime = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("application/octet-stream");
    if !mime.trim().to_ascii_lowercase().starts_with("application/octet-stream") {
        return Err(ApiError::unsupported_media(format!(
            "upload the .spall file as application/octet-stream, not '{mime}'"
        )));
    }
    let body = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(format!("the model file is over the body limit: {}", e.body_text()))
        } else {
            ApiError::malformed(e.body_text())
        }
    })?;
    let make_default = query.default.unwrap_or(false);
    let store = std::sync::Arc::clone(&state.models);
    let outcome = state.run_cpu(move || store.install(&id, &body, make_default)).await?;
    match outcome {
        Ok((summary, created)) => {
            state.metrics.record_model_swap();
            let status = if created { StatusCode::CREATED } else { StatusCode::OK };
            Ok((status, Json(summary)).into_response())
        }
        Err(err) => {
            state.metrics.record_model_rejected();
            Err(store_error(err))
        }
    }
}

pub async fn delete_model(State(state): State<AppState>, Path(id): Path<String>) -> Result<StatusCode, ApiError> {
    state.models.unload(&id).map_err(store_error)?;
    state.metrics.record_model_swap();
    Ok(StatusCode::NO_CONTENT)
}
