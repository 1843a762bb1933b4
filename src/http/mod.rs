//! The HTTP service (axum over hyper): diagnosis, model management, background jobs, health and metrics.
//!
//! - [`router`]: the routes, their access, the layers, and the route table the documentation is checked against;
//! - [`state`]: what every handler shares ([`AppState`]), built from [`ServiceConfig`];
//! - [`extract`]: the one Content-Type rule, extractors whose rejections are [`ApiError`]s, the diagnosis-permit
//!   guard; [`limits`]: early 413 and body deadlines; [`error`]: [`ApiError`] and every module error's status;
//! - [`server`]: connections (timeouts, a bound, graceful shutdown); [`wire`]: JSON bodies for hyper's own
//!   parse-error answers;
//! - handlers: [`diagnose`], [`models`], [`machines`] (machines, promotion, commission), [`recordings`] (a machine's
//!   healthy recordings), [`jobs_api`], [`ops`]; [`auth`] guards the admin routes.
//!
//! The async layer only moves bytes and state: every CPU-heavy step (spectra, SVM, file parsing) runs on the
//! dedicated diagnosis thread pool (rayon) or the job workers, and every wait on the disk on a blocking thread,
//! never on the tokio runtime's threads. Every response carries an `x-request-id`; every failure is one
//! [`ApiError`] JSON body.

pub mod auth;
pub mod config;
pub mod diagnose;
pub mod error;
pub mod extract;
pub mod jobs_api;
pub mod limits;
pub mod machines;
pub mod metrics;
pub mod models;
pub mod ops;
pub mod recordings;
pub mod router;
pub mod server;
pub mod state;
pub mod web;
pub mod wire;

pub use config::{LogFormat, Secret, ServiceConfig};
pub use error::{ApiError, ErrorCode};
pub use ops::OPENAPI_YAML;
pub use router::{route_table, router, Access, RouteSpec};
pub use server::{serve, ServerLimits};
pub use state::{AppState, StartupError};

/// Resolves on SIGTERM or Ctrl-C.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
    tracing::info!("shutdown signal received: finishing requests in progress");
}
