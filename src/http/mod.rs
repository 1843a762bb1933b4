//! The HTTP service (axum): diagnosis, model management, background jobs, health and metrics.
//!
//! The async layer only moves bytes and state: every CPU-heavy step (spectra, SVM, file parsing) runs on the
//! dedicated diagnosis thread pool (rayon) or the job workers, never on the tokio runtime's threads.
//! Every response carries an `x-request-id`; every failure is one [`ApiError`] JSON body.

pub mod auth;
pub mod config;
pub mod error;
pub mod metrics;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use tower_http::request_id::{MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

pub use config::{LogFormat, ServiceConfig};
pub use error::ApiError;

use crate::jobs::JobManager;
use metrics::Metrics;

/// The OpenAPI description served at `/openapi.yaml`, the same file as the repository's.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// Shared state of every handler; cheap to clone.
#[derive(Debug, Clone)]
pub struct AppState {
    pub config: Arc<ServiceConfig>,
    pub admin_token: Option<Arc<str>>,
    pub metrics: Arc<Metrics>,
    pub jobs: JobManager,
}

/// Request ids: a per-process random prefix and a counter, unique without a UUID dependency.
#[derive(Debug, Clone)]
struct CountingRequestId {
    prefix: Arc<str>,
    next: Arc<AtomicU64>,
}

impl MakeRequestId for CountingRequestId {
    fn make_request_id<B>(&mut self, _request: &axum::http::Request<B>) -> Option<RequestId> {
        let n = self.next.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{}-{n:08x}", self.prefix)).ok().map(RequestId::new)
    }
}

/// Build the application router over a state; tests and `main` use the same one.
pub fn router(state: AppState) -> Router {
    let request_id_header = header::HeaderName::from_static("x-request-id");
    let make_id = CountingRequestId {
        prefix: format!("{:08x}", rand::random::<u32>()).into(),
        next: Arc::new(AtomicU64::new(0)),
    };
    let body_limit = state.config.max_body_bytes;
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics_text))
        .route("/openapi.yaml", get(openapi))
        .fallback(not_found)
        .layer(middleware::from_fn_with_state(state.clone(), track_metrics))
        .layer(axum::extract::DefaultBodyLimit::max(body_limit))
        .layer(TraceLayer::new_for_http().make_span_with(|request: &Request| {
            let id = request.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
            tracing::info_span!("request", method = %request.method(), uri = %request.uri(), request_id = %id)
        }))
        .layer(PropagateRequestIdLayer::new(request_id_header.clone()))
        .layer(SetRequestIdLayer::new(request_id_header, make_id))
        .with_state(state)
}

async fn track_metrics(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let started = Instant::now();
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".to_string());
    let method = request.method().to_string();
    let response = next.run(request).await;
    state.metrics.record_request(&method, &route, response.status().as_u16(), started.elapsed());
    response
}

async fn healthz() -> impl IntoResponse {
    axum::Json(serde_json::json!({ "status": "ok", "version": env!("CARGO_PKG_VERSION") }))
}

async fn metrics_text(State(state): State<AppState>) -> impl IntoResponse {
    state.metrics.set_job_states(&state.jobs.state_counts());
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], state.metrics.render())
}

async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML)
}

async fn not_found(request: Request) -> ApiError {
    ApiError::not_found(format!("no route {} {}", request.method(), request.uri().path()))
}

/// Map a status to its JSON error for layers that fail before a handler runs.
pub fn status_error(status: StatusCode) -> ApiError {
    ApiError::new(status, "http_error", status.canonical_reason().unwrap_or("error"))
}
