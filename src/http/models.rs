//! `GET /v1/models`, `GET /v1/models/{id}`, `PUT` and `DELETE /v1/admin/models/{id}`.

use std::sync::Arc;

use axum::extract::State;
use axum::http::StatusCode;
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

pub async fn get_model(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<ModelSummary>, ApiError> {
    check_id(&id)?;
    let model = state.models.get(Some(&id))?;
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
