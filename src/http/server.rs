//! Accepting and serving connections with hyper's HTTP/1.1 server directly (axum's `serve` sets no timeouts and no
//! bound on connections):
//!
//! - a header-read timeout, which hyper runs from when a connection waits for a request (opened, or its previous
//!   response written), so it also closes idle keep-alive connections and those that send half a request line;
//! - at most `max_connections` connections, kept below the process' open-file limit so accepting can never run out
//!   of descriptors (which would starve `/healthz`): when full, the connection idle the longest (no request in
//!   progress, which includes one still sending its headers) is closed to make room, and when none is idle the new
//!   one gets a 503 and is closed;
//! - shutdown: stop accepting, let every connection finish its request in progress and close, and after the grace
//!   period close what is left (idle and half-sent connections do not hold the process).

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::{AbortHandle, JoinSet};
use tower::ServiceExt;

use super::error::ApiError;
use super::state::AppState;
use super::wire::JsonParseErrors;

/// Descriptors kept free of connections for model files, uploads, job records and logs.
const RESERVED_FDS: usize = 64;

/// The connection-level limits, from the service's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServerLimits {
    pub header_timeout: Duration,
    pub max_connections: usize,
    pub shutdown_grace: Duration,
}

impl ServerLimits {
    pub fn of(state: &AppState) -> Self {
        Self {
            header_timeout: state.timeouts.header,
            max_connections: state.config.max_connections,
            shutdown_grace: state.timeouts.shutdown_grace,
        }
    }
}

/// The soft limit on open files (Linux `/proc/self/limits`), when it can be read.
fn open_file_limit() -> Option<usize> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// Connections at most: the configured number, below the open-file limit less a reserve.
pub fn effective_max_connections(configured: usize) -> usize {
    let bound = open_file_limit().map_or(usize::MAX, |fds| fds.saturating_sub(RESERVED_FDS).max(8));
    configured.clamp(1, bound)
}

/// What the accept loop knows of one open connection.
#[derive(Debug)]
struct Connection {
    in_flight: AtomicUsize,
    idle_since: Mutex<Instant>,
}

impl Connection {
    fn idle_since(&self) -> Option<Instant> {
        (self.in_flight.load(Ordering::Acquire) == 0)
            .then(|| *self.idle_since.lock().unwrap_or_else(|p| p.into_inner()))
    }
}

/// An open connection and the handle that closes it (set once its task is spawned).
type OpenConnection = (Arc<Connection>, Option<AbortHandle>);

/// The open connections, for the bound and the eviction of idle ones.
#[derive(Debug, Default)]
struct Tracker {
    open: Mutex<BTreeMap<u64, OpenConnection>>,
    next: AtomicU64,
}

impl Tracker {
    fn len(&self) -> usize {
        self.open.lock().unwrap_or_else(|p| p.into_inner()).len()
    }

    fn register(&self) -> (u64, Arc<Connection>) {
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let conn = Arc::new(Connection { in_flight: AtomicUsize::new(0), idle_since: Mutex::new(Instant::now()) });
        self.open.lock().unwrap_or_else(|p| p.into_inner()).insert(id, (Arc::clone(&conn), None));
        (id, conn)
    }

    fn set_abort(&self, id: u64, handle: AbortHandle) {
        if let Some(entry) = self.open.lock().unwrap_or_else(|p| p.into_inner()).get_mut(&id) {
            entry.1 = Some(handle);
        }
    }

    fn remove(&self, id: u64) {
        self.open.lock().unwrap_or_else(|p| p.into_inner()).remove(&id);
    }

    /// Close the connection idle the longest; answers whether there was one.
    fn evict_idle(&self) -> bool {
        let mut open = self.open.lock().unwrap_or_else(|p| p.into_inner());
        let oldest = open
            .iter()
            .filter_map(|(id, (conn, handle))| Some((*id, conn.idle_since()?, handle.as_ref()?)))
            .min_by_key(|(_, since, _)| *since)
            .map(|(id, _, handle)| (id, handle.clone()));
        match oldest {
            Some((id, handle)) => {
                handle.abort();
                open.remove(&id);
                true
            }
            None => false,
        }
    }
}

/// Removes a connection from the tracker when its task ends, however it ends.
struct Registered {
    tracker: Arc<Tracker>,
    id: u64,
}

impl Drop for Registered {
    fn drop(&mut self) {
        self.tracker.remove(self.id);
    }
}

/// Serve `router` on `listener` until `shutdown` resolves, then let requests in progress finish (up to the grace
/// period) and close every connection.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: ServerLimits,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let max = effective_max_connections(limits.max_connections);
    tracing::info!(max_connections = max, header_timeout_s = limits.header_timeout.as_secs_f64(), "serving");
    let tracker = Arc::new(Tracker::default());
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = JoinSet::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            Some(_) = tasks.join_next(), if !tasks.is_empty() => {}
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => {
                    if tracker.len() >= max && !tracker.evict_idle() {
                        tasks.spawn(refuse(stream));
                        continue;
                    }
                    let (id, conn) = tracker.register();
                    let registered = Registered { tracker: Arc::clone(&tracker), id };
                    let task = serve_connection(stream, router.clone(), conn, limits.header_timeout, stop_rx.clone());
                    let handle = tasks.spawn(async move {
                        let _registered = registered;
                        task.await;
                    });
                    tracker.set_abort(id, handle);
                }
                Err(err) => {
                    // Out of descriptors despite the bound (files held by uploads): make room, then retry.
                    tracing::warn!(error = %err, "accept failed");
                    tracker.evict_idle();
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
            },
        }
    }
    drop(listener);
    let _ = stop_tx.send(true);
    let drained =
        tokio::time::timeout(limits.shutdown_grace, async { while tasks.join_next().await.is_some() {} }).await;
    if drained.is_err() {
        tracing::warn!(open = tasks.len(), "closing connections still open after the shutdown grace period");
        tasks.abort_all();
        while tasks.join_next().await.is_some() {}
    }
    Ok(())
}

/// One connection: HTTP/1.1 with the header timeout, until it closes or a shutdown asks it to.
async fn serve_connection(
    stream: TcpStream,
    router: Router,
    conn: Arc<Connection>,
    header_timeout: Duration,
    mut stop: watch::Receiver<bool>,
) {
    let service = hyper::service::service_fn(move |request: hyper::Request<Incoming>| {
        let (router, conn) = (router.clone(), Arc::clone(&conn));
        async move {
            conn.in_flight.fetch_add(1, Ordering::AcqRel);
            let response = router.oneshot(request.map(Body::new)).await;
            *conn.idle_since.lock().unwrap_or_else(|p| p.into_inner()) = Instant::now();
            conn.in_flight.fetch_sub(1, Ordering::AcqRel);
            response
        }
    });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder.timer(TokioTimer::new()).header_read_timeout(header_timeout).keep_alive(true);
    let connection = builder.serve_connection(TokioIo::new(JsonParseErrors::new(stream)), service);
    tokio::pin!(connection);
    let mut stopping = false;
    loop {
        tokio::select! {
            outcome = connection.as_mut() => {
                if let Err(err) = outcome {
                    tracing::debug!(error = %err, "connection ended with an error");
                }
                return;
            }
            changed = stop.changed(), if !stopping => {
                stopping = true;
                if changed.is_ok() {
                    connection.as_mut().graceful_shutdown();
                }
            }
        }
    }
}

/// Answer a connection beyond the bound with 503 and close it.
async fn refuse(mut stream: TcpStream) {
    let body =
        ApiError::unavailable("the service is at its limit of open connections (SPALL_MAX_CONNECTIONS)", 1).body_json();
    let answer = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: 1\r\nconnection: close\r\n\
         content-length: {}\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let _ = stream.write_all(answer.as_bytes()).await;
        let _ = stream.shutdown().await;
    })
    .await;
}
