//! Load benchmark of the real service over loopback HTTP: binary diagnose requests (little-endian f32 bodies)
//! from N concurrent keep-alive connections for a fixed time.
//!
//! The server is the same router `spall serve` runs (same tracing filter, same multi-threaded runtime with one
//! worker per core, same diagnosis pool), started in-process on 127.0.0.1:0; the client (reqwest, one pooled
//! client, one task per connection) runs on its own single-threaded runtime in the same process, so client and
//! server share the machine's cores exactly as an external load generator on the same host would.
//!
//! Scenarios (arguments select them; none means all four):
//! - `small`: a 1 s, 12 kHz record (12 000 samples, 48 kB body);
//! - `large`: a 4 s, 64 kHz record (256 000 samples, 1 MB body);
//! - `soak`: `small` for 60 s, sampling the process RSS (`/proc/self/status` VmRSS) every second;
//! - `saturation`: `small` against a second server with `SPALL_MAX_CONCURRENT_DIAGNOSES=8`, first from 50 then
//!   from 512 connections whose clients retry at once (they ignore `Retry-After`, the hard case): goodput (200s per
//!   second) at 512 as a share of that at 50. Needs an open-file limit above about 1100 (`ulimit -n`).
//!
//! Settings (environment): `SPALL_BENCH_MODEL` (default `models/default.spall`), `SPALL_BENCH_CONNECTIONS`
//! (default 8), `SPALL_BENCH_SECONDS` (default 10; the soak is 60 s unless `SPALL_BENCH_SOAK_SECONDS`).
//! Every run is bounded both in time and in request count (`MAX_REQUESTS`), and talks to loopback only.
//!
//! `cargo bench --bench http_load -- small large soak`

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::http::{AppState, ServiceConfig};

/// Upper bound on the requests of one scenario, whatever its duration.
const MAX_REQUESTS: u64 = 5_000_000;
/// A request slower than this counts as an error (the client gives up on it).
const REQUEST_TIMEOUT: Duration = Duration::from_secs(10);
const RPM: f64 = 1797.0;

struct Scenario {
    name: &'static str,
    sample_rate_hz: f64,
    duration_s: f64,
    run_for: Duration,
    sample_rss: bool,
}

#[derive(Debug, Default)]
struct RssTrace {
    samples_kib: Vec<u64>,
}

/// Latencies in fixed buckets, 10 µs wide up to 200 ms and 1 ms wide from there to 10 s (one overflow bucket
/// beyond), so the client's memory stays constant however long the run and the RSS trace shows the server's.
#[derive(Clone)]
struct Latencies {
    buckets: Vec<u64>,
    max_us: u64,
}

const FINE_US: u64 = 10;
const FINE_BUCKETS: usize = 20_000;
const COARSE_US: u64 = 1_000;
const COARSE_BUCKETS: usize = 9_800;
const BUCKETS: usize = FINE_BUCKETS + COARSE_BUCKETS;

impl Latencies {
    fn new() -> Self {
        Self { buckets: vec![0; BUCKETS + 1], max_us: 0 }
    }

    fn bucket_of(us: u64) -> usize {
        let fine_end = FINE_US * FINE_BUCKETS as u64;
        if us < fine_end {
            (us / FINE_US) as usize
        } else {
            (FINE_BUCKETS + ((us - fine_end) / COARSE_US) as usize).min(BUCKETS)
        }
    }

    /// The upper edge of bucket `i`, µs.
    fn edge_us(i: usize) -> u64 {
        if i < FINE_BUCKETS {
            (i as u64 + 1) * FINE_US
        } else {
            FINE_US * FINE_BUCKETS as u64 + (i - FINE_BUCKETS) as u64 * COARSE_US + COARSE_US
        }
    }

    fn record(&mut self, elapsed: Duration) {
        let us = elapsed.as_micros().min(u128::from(u64::MAX)) as u64;
        self.buckets[Self::bucket_of(us)] += 1;
        self.max_us = self.max_us.max(us);
    }

    fn merge(&mut self, other: &Self) {
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a += b;
        }
        self.max_us = self.max_us.max(other.max_us);
    }

    fn count(&self) -> u64 {
        self.buckets.iter().sum()
    }

    /// The upper edge of the bucket holding the `q` quantile, in ms (the max when it falls in the overflow).
    fn quantile_ms(&self, q: f64) -> f64 {
        let total = self.count();
        if total == 0 {
            return f64::NAN;
        }
        let rank = ((q * total as f64).ceil() as u64).clamp(1, total);
        let mut seen = 0;
        for (i, &n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= rank {
                let edge_us = if i == BUCKETS { self.max_us } else { Self::edge_us(i) };
                return edge_us.min(self.max_us) as f64 / 1000.0;
            }
        }
        self.max_us as f64 / 1000.0
    }
}

struct Outcome {
    requests: u64,
    /// Answered 200.
    ok: u64,
    /// Answered 503 with Retry-After (a correct refusal, not an error).
    refused: u64,
    errors: u64,
    elapsed: Duration,
    latencies: Latencies,
    rss: RssTrace,
    first_error: Option<String>,
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// A seeded housing signal: white noise plus decaying 3 kHz bursts at the 6205's outer-race rate, so the
/// diagnosis walks the same path as for a real faulty record.
fn signal(sample_rate_hz: f64, duration_s: f64, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let burst_rate_hz = 3.585 * RPM / 60.0;
    let n = (sample_rate_hz * duration_s).round() as usize;
    (0..n)
        .map(|i| {
            let t = i as f64 / sample_rate_hz;
            let since = (t * burst_rate_hz % 1.0) / burst_rate_hz;
            let burst = 2.0 * (-since * 900.0).exp() * (std::f64::consts::TAU * 3000.0 * since).sin();
            (rng.random_range(-0.5..0.5) + burst) as f32
        })
        .collect()
}

fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn service_config(models_dir: &std::path::Path, data_dir: &std::path::Path, extra: &[&str]) -> ServiceConfig {
    use clap::Parser;
    #[derive(Parser)]
    struct Args {
        #[command(flatten)]
        config: ServiceConfig,
    }
    let mut argv = vec![
        "spall".to_string(),
        "--addr".into(),
        "127.0.0.1:0".into(),
        "--models-dir".into(),
        models_dir.display().to_string(),
        "--data-dir".into(),
        data_dir.display().to_string(),
    ];
    argv.extend(extra.iter().map(|a| a.to_string()));
    Args::parse_from(argv).config
}

/// Start the service as `spall serve` does (with `extra` flags), on its own runtime thread; returns its base URL.
fn start_server(model: &[u8], extra: &[&str]) -> (String, tempfile::TempDir, tempfile::TempDir) {
    let models_dir = tempfile::tempdir().expect("models tempdir");
    let data_dir = tempfile::tempdir().expect("data tempdir");
    std::fs::write(models_dir.path().join("default.spall"), model).expect("writing the model");
    let config = service_config(models_dir.path(), data_dir.path(), extra);
    let state = AppState::build(config).expect("starting the service");
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("server runtime");
        runtime.block_on(async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("binding loopback");
            addr_tx.send(listener.local_addr().expect("local addr")).expect("sending the address");
            let limits = spall::http::ServerLimits::of(&state);
            spall::http::serve(listener, spall::http::router(state), limits, std::future::pending())
                .await
                .expect("serving");
        });
    });
    let addr = addr_rx.recv().expect("server address");
    (format!("http://{addr}"), models_dir, data_dir)
}

fn run(base: &str, scenario: &Scenario, connections: usize) -> Outcome {
    let body = axum::body::Bytes::from(
        signal(scenario.sample_rate_hz, scenario.duration_s, 7)
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<_>>(),
    );
    let url = format!("{base}/v1/diagnose?sample_rate_hz={}&shaft_speed_rpm={RPM}", scenario.sample_rate_hz);
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("client runtime");
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(connections)
        .timeout(REQUEST_TIMEOUT)
        .build()
        .expect("client");
    // Warm-up: the FFT plans and the connection pool, outside the measured window.
    runtime.block_on(async {
        for _ in 0..connections.max(4) {
            let _ = client
                .post(&url)
                .header("content-type", "application/octet-stream")
                .body(body.clone())
                .send()
                .await
                .and_then(|r| r.error_for_status());
        }
    });

    let stop = Arc::new(AtomicBool::new(false));
    let sampler = scenario.sample_rss.then(|| {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut trace = RssTrace::default();
            while !stop.load(Ordering::Relaxed) {
                if let Some(kib) = rss_kib() {
                    trace.samples_kib.push(kib);
                }
                std::thread::sleep(Duration::from_secs(1));
            }
            trace
        })
    });

    let issued = Arc::new(AtomicU64::new(0));
    let ok = Arc::new(AtomicU64::new(0));
    let refused = Arc::new(AtomicU64::new(0));
    let errors = Arc::new(AtomicU64::new(0));
    let first_error = Arc::new(Mutex::new(None::<String>));
    let started = Instant::now();
    let deadline = started + scenario.run_for;
    let latencies = runtime.block_on(async {
        let mut tasks = Vec::with_capacity(connections);
        for _ in 0..connections {
            let (client, url, body) = (client.clone(), url.clone(), body.clone());
            let (issued, errors, first_error) = (Arc::clone(&issued), Arc::clone(&errors), Arc::clone(&first_error));
            let (ok, refused) = (Arc::clone(&ok), Arc::clone(&refused));
            tasks.push(tokio::spawn(async move {
                let mut latencies = Latencies::new();
                while Instant::now() < deadline && issued.fetch_add(1, Ordering::Relaxed) < MAX_REQUESTS {
                    let sent = Instant::now();
                    let outcome = async {
                        let response = client
                            .post(&url)
                            .header("content-type", "application/octet-stream")
                            .body(body.clone())
                            .send()
                            .await
                            .map_err(|e| e.to_string())?;
                        let status = response.status();
                        let retry_after = response.headers().contains_key("retry-after");
                        let text = response.bytes().await.map_err(|e| e.to_string())?;
                        if status.is_success() {
                            ok.fetch_add(1, Ordering::Relaxed);
                            Ok(())
                        } else if status == 503 && retry_after {
                            refused.fetch_add(1, Ordering::Relaxed);
                            Ok(())
                        } else {
                            Err(format!("status {status}: {}", String::from_utf8_lossy(&text)))
                        }
                    }
                    .await;
                    latencies.record(sent.elapsed());
                    if let Err(e) = outcome {
                        errors.fetch_add(1, Ordering::Relaxed);
                        first_error.lock().expect("error slot").get_or_insert(e);
                    }
                }
                latencies
            }));
        }
        let mut all = Latencies::new();
        for task in tasks {
            all.merge(&task.await.expect("client task"));
        }
        all
    });
    let elapsed = started.elapsed();
    stop.store(true, Ordering::Relaxed);
    let rss = sampler.map(|s| s.join().expect("rss sampler")).unwrap_or_default();
    let first_error = first_error.lock().expect("error slot").take();
    Outcome {
        requests: latencies.count(),
        ok: ok.load(Ordering::Relaxed),
        refused: refused.load(Ordering::Relaxed),
        errors: errors.load(Ordering::Relaxed),
        elapsed,
        latencies,
        rss,
        first_error,
    }
}

fn report(scenario: &Scenario, connections: usize, outcome: &Outcome) {
    let l = &outcome.latencies;
    println!(
        "{:<6} {} s @ {} Hz, {} connections, {:.1} s: {:.0} requests/s, goodput {:.0}/s ({} requests: {} ok, {} \
         refused 503, {} errors); latency ms p50 {:.2} p90 {:.2} p99 {:.2} max {:.2}",
        scenario.name,
        scenario.duration_s,
        scenario.sample_rate_hz,
        connections,
        outcome.elapsed.as_secs_f64(),
        outcome.requests as f64 / outcome.elapsed.as_secs_f64(),
        outcome.ok as f64 / outcome.elapsed.as_secs_f64(),
        outcome.requests,
        outcome.ok,
        outcome.refused,
        outcome.errors,
        l.quantile_ms(0.50),
        l.quantile_ms(0.90),
        l.quantile_ms(0.99),
        l.max_us as f64 / 1000.0,
    );
    if let Some(e) = &outcome.first_error {
        println!("       first error: {e}");
    }
    let rss = &outcome.rss.samples_kib;
    if let (Some(first), Some(last), Some(max)) = (rss.first(), rss.last(), rss.iter().max()) {
        println!(
            "       RSS MiB start {:.1} end {:.1} max {:.1} ({} samples, 1 s apart; second-half drift {:+.1})",
            *first as f64 / 1024.0,
            *last as f64 / 1024.0,
            *max as f64 / 1024.0,
            rss.len(),
            (*last as f64 - rss[rss.len() / 2] as f64) / 1024.0,
        );
    }
}

fn main() {
    // `cargo bench` passes `--bench`; anything else not starting with `-` names a scenario.
    let wanted: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let model_path = std::env::var_os("SPALL_BENCH_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("models/default.spall"));
    let model = std::fs::read(&model_path).unwrap_or_else(|e| {
        eprintln!(
            "http_load: cannot read the model {} ({e}); set SPALL_BENCH_MODEL to a .spall file",
            model_path.display()
        );
        std::process::exit(2)
    });
    let filter = tracing_subscriber::EnvFilter::try_from_env("SPALL_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,tower_http=info"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();

    let connections: usize = env_or("SPALL_BENCH_CONNECTIONS", 8usize).max(1);
    let seconds: f64 = env_or("SPALL_BENCH_SECONDS", 10.0f64).clamp(0.5, 600.0);
    let soak_seconds: f64 = env_or("SPALL_BENCH_SOAK_SECONDS", 60.0f64).clamp(1.0, 3600.0);
    let scenarios = [
        Scenario {
            name: "small",
            sample_rate_hz: 12_000.0,
            duration_s: 1.0,
            run_for: Duration::from_secs_f64(seconds),
            sample_rss: false,
        },
        Scenario {
            name: "large",
            sample_rate_hz: 64_000.0,
            duration_s: 4.0,
            run_for: Duration::from_secs_f64(seconds),
            sample_rss: false,
        },
        Scenario {
            name: "soak",
            sample_rate_hz: 12_000.0,
            duration_s: 1.0,
            run_for: Duration::from_secs_f64(soak_seconds),
            sample_rss: true,
        },
    ];
    let selected = |name: &str| wanted.is_empty() || wanted.iter().any(|w| w == name);
    if scenarios.iter().any(|s| selected(s.name)) {
        let (base, _models_dir, _data_dir) = start_server(&model, &[]);
        println!("http_load: model {}, server {base}", model_path.display());
        for scenario in scenarios.iter().filter(|s| selected(s.name)) {
            let outcome = run(&base, scenario, connections);
            report(scenario, connections, &outcome);
        }
    }
    if selected("saturation") {
        saturation(&model, seconds);
    }
}

/// Goodput at 512 connections against the capacity at 50, with 8 diagnoses at once (see the module docs).
fn saturation(model: &[u8], seconds: f64) {
    let (base, _models_dir, _data_dir) = start_server(model, &["--max-concurrent-diagnoses", "8"]);
    println!("http_load: saturation, SPALL_MAX_CONCURRENT_DIAGNOSES=8, server {base}");
    let scenario = Scenario {
        name: "satur.",
        sample_rate_hz: 12_000.0,
        duration_s: 1.0,
        run_for: Duration::from_secs_f64(seconds),
        sample_rss: false,
    };
    let capacity = run(&base, &scenario, 50);
    report(&scenario, 50, &capacity);
    let flooded = run(&base, &scenario, 512);
    report(&scenario, 512, &flooded);
    let rate = |o: &Outcome| o.ok as f64 / o.elapsed.as_secs_f64();
    println!(
        "       goodput at 512 connections: {:.0} % of the {:.0}/s at 50 (goal: at least 80 %)",
        100.0 * rate(&flooded) / rate(&capacity),
        rate(&capacity)
    );
}
