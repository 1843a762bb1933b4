//! Operations routes: `GET /healthz`, `GET /readyz`, `GET /metrics`, `GET /openapi.yaml`, and the answers for
//! unknown routes and methods.

use axum::extract::{Request, State};
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;

use super::error::{ApiError, ErrorCode};
use super::state::AppState;

/// The OpenAPI description served at `/openapi.yaml`, the same file as the repository's.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// The process is up.
pub async fn healthz() -> impl IntoResponse {
    Json(serde_json::json!({ "status": "ok", "version": env!("CARGO_PKG_VERSION") }))
}

/// A default model is loaded, so diagnoses can be answered.
pub async fn readyz(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    match state.models.default_id() {
        Some(id) => Ok(Json(serde_json::json!({ "status": "ready", "default_model": id }))),
        None => Err(ApiError::unavailable(
            "no default model is loaded; put one in the models folder or upload it with PUT /v1/admin/models/{id}?default=true",
            30,
        )),
    }
}

pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    state.metrics.set_job_states(&state.jobs.state_counts());
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], state.metrics.render())
}

pub async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML)
}

pub async fn not_found(request: Request) -> ApiError {
    ApiError::not_found(format!("no route {} {}", request.method(), request.uri().path()))
}

pub async fn method_not_allowed(request: Request) -> ApiError {
    ApiError::new(
        ErrorCode::MethodNotAllowed,
        format!("{} is not allowed on {} (the Allow header lists what is)", request.method(), request.uri().path()),
    )
}
