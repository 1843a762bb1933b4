//! The routes and the layers around them. [`route_table`] lists every (method, path) the router serves, built from
//! the same list the router is, so documentation checks read it instead of the source.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, Method};
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::routing::{on, MethodFilter, MethodRouter};
use axum::Router;
use tower_http::request_id::{MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

use super::state::AppState;
use super::{auth, diagnose, error, jobs_api, limits, machines, models, ops, recordings, web};

/// Who may call a route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Public,
    /// Needs `Authorization: Bearer <SPALL_ADMIN_TOKEN>`.
    Admin,
}

/// One route of the service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RouteSpec {
    pub method: Method,
    /// The path template, as axum and OpenAPI write it (`/v1/models/{id}`).
    pub path: &'static str,
    pub access: Access,
}

type Endpoint = (Method, &'static str, Access, MethodRouter<AppState>);

/// One route: the method is given once and both the table and the router use it.
fn endpoint<H, T>(method: Method, path: &'static str, access: Access, handler: H) -> Endpoint
where
    H: axum::handler::Handler<T, AppState>,
    T: 'static,
{
    // Every method of the list below is a standard one, which a filter always exists for.
    let filter = MethodFilter::try_from(method.clone()).unwrap_or(MethodFilter::GET);
    (method, path, access, on(filter, handler))
}

/// Every route with its handler: the one list the router and [`route_table`] are made from.
fn endpoints() -> Vec<Endpoint> {
    use Access::{Admin, Public};
    vec![
        endpoint(Method::POST, "/v1/diagnose", Public, diagnose::diagnose_record),
        endpoint(Method::POST, "/v1/diagnose/files", Public, diagnose::diagnose_files),
        endpoint(Method::GET, "/v1/models", Public, models::list_models),
        endpoint(Method::GET, "/v1/models/{id}", Public, models::get_model),
        endpoint(Method::GET, "/v1/models/{id}/file", Public, models::get_model_file),
        endpoint(Method::PUT, "/v1/admin/models/{id}", Admin, models::put_model),
        endpoint(Method::DELETE, "/v1/admin/models/{id}", Admin, models::delete_model),
        endpoint(Method::GET, "/v1/machines", Public, machines::list_machines),
        endpoint(Method::GET, "/v1/machines/{id}", Public, machines::get_machine),
        endpoint(Method::PUT, "/v1/admin/machines/{id}", Admin, machines::put_machine),
        endpoint(Method::DELETE, "/v1/admin/machines/{id}", Admin, machines::delete_machine),
        endpoint(Method::PUT, "/v1/admin/machines/{id}/default-model", Admin, machines::promote_model),
        endpoint(Method::POST, "/v1/admin/machines/{id}/commission", Admin, machines::start_commission),
        endpoint(Method::GET, "/v1/machines/{id}/recordings", Public, recordings::list_recordings),
        endpoint(Method::PUT, "/v1/admin/machines/{id}/recordings/{name}", Admin, recordings::put_recording),
        endpoint(Method::DELETE, "/v1/admin/machines/{id}/recordings/{name}", Admin, recordings::delete_recording),
        endpoint(Method::POST, "/v1/admin/training-sets", Admin, jobs_api::start_training_set),
        endpoint(Method::GET, "/v1/jobs", Public, jobs_api::list_jobs),
        endpoint(Method::GET, "/v1/jobs/{id}", Public, jobs_api::get_job),
        endpoint(Method::DELETE, "/v1/jobs/{id}", Admin, jobs_api::cancel_job),
        endpoint(Method::GET, "/", Public, web::index),
        endpoint(Method::GET, "/healthz", Public, ops::healthz),
        endpoint(Method::GET, "/readyz", Public, ops::readyz),
        endpoint(Method::GET, "/metrics", Public, ops::metrics),
        endpoint(Method::GET, "/openapi.yaml", Public, ops::openapi),
    ]
}

/// Every (method, path, access) the router serves.
pub fn route_table() -> Vec<RouteSpec> {
    endpoints().into_iter().map(|(method, path, access, _)| RouteSpec { method, path, access }).collect()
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
    let mut routes = Router::new();
    for (_, path, access, method_router) in endpoints() {
        let method_router = match access {
            Access::Public => method_router,
            Access::Admin => {
                method_router.route_layer(middleware::from_fn_with_state(state.clone(), auth::require_admin))
            }
        };
        routes = routes.route(path, method_router);
    }
    routes
        .fallback(ops::not_found)
        // After every route: axum's own 405 has an empty body, and every failure here is one JSON error.
        .method_not_allowed_fallback(ops::method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), limits::body_limits))
        .layer(axum::extract::DefaultBodyLimit::max(state.config.max_body_bytes))
        .layer(middleware::from_fn(error::log_internal_errors))
        .layer(middleware::from_fn_with_state(state.clone(), track_metrics))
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
