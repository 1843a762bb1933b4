//! Prometheus metrics in the text exposition format, kept in memory.
//!
//! Routes are labelled by their matched pattern (`/v1/models/{id}`), never the raw path, so the label set stays
//! bounded whatever clients send.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;
use std::time::Duration;

/// Upper bounds of the latency buckets, seconds.
const LATENCY_BUCKETS_S: [f64; 14] =
    [0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0];

#[derive(Debug, Default, Clone)]
struct Histogram {
    buckets: [u64; LATENCY_BUCKETS_S.len()],
    count: u64,
    sum_s: f64,
}

#[derive(Debug, Default)]
struct Inner {
    requests: BTreeMap<(String, String, u16), u64>,
    latency: BTreeMap<String, Histogram>,
    diagnoses: BTreeMap<String, u64>,
    model_swaps: u64,
    models_rejected: u64,
    jobs: BTreeMap<String, i64>,
}

/// Process-wide counters; cheap to update from every request.
#[derive(Debug, Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
}

impl Metrics {
    fn with<R>(&self, f: impl FnOnce(&mut Inner) -> R) -> R {
        // A poisoned lock only means another thread panicked mid-update of a counter: the counts are still usable.
        let mut guard = self.inner.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        f(&mut guard)
    }

    pub fn record_request(&self, method: &str, route: &str, status: u16, elapsed: Duration) {
        let seconds = elapsed.as_secs_f64();
        self.with(|m| {
            *m.requests.entry((method.to_string(), route.to_string(), status)).or_default() += 1;
            let h = m.latency.entry(route.to_string()).or_default();
            h.count += 1;
            h.sum_s += seconds;
            for (bucket, bound) in h.buckets.iter_mut().zip(LATENCY_BUCKETS_S) {
                if seconds <= bound {
                    *bucket += 1;
                }
            }
        });
    }

    pub fn record_diagnosis(&self, label: &str) {
        self.with(|m| *m.diagnoses.entry(label.to_string()).or_default() += 1);
    }

    pub fn record_model_swap(&self) {
        self.with(|m| m.model_swaps += 1);
    }

    pub fn record_model_rejected(&self) {
        self.with(|m| m.models_rejected += 1);
    }

    /// Set the number of jobs currently in each state.
    pub fn set_job_states(&self, counts: &[(&str, i64)]) {
        self.with(|m| {
            m.jobs.clear();
            for (state, n) in counts {
                m.jobs.insert((*state).to_string(), *n);
            }
        });
    }

    /// The exposition text.
    pub fn render(&self) -> String {
        self.with(|m| {
            let mut out = String::new();
            // Writing to a String cannot fail; the results are ignored on purpose.
            let _ = writeln!(out, "# HELP spall_http_requests_total HTTP requests by method, route and status.");
            let _ = writeln!(out, "# TYPE spall_http_requests_total counter");
            for ((method, route, status), n) in &m.requests {
                let _ = writeln!(
                    out,
                    "spall_http_requests_total{{method=\"{method}\",route=\"{}\",status=\"{status}\"}} {n}",
                    escape(route)
                );
            }
            let _ = writeln!(out, "# HELP spall_http_request_duration_seconds Request latency by route.");
            let _ = writeln!(out, "# TYPE spall_http_request_duration_seconds histogram");
            for (route, h) in &m.latency {
                let route = escape(route);
                for (count, bound) in h.buckets.iter().zip(LATENCY_BUCKETS_S) {
                    let _ = writeln!(
                        out,
                        "spall_http_request_duration_seconds_bucket{{route=\"{route}\",le=\"{bound}\"}} {count}"
                    );
                }
                let _ = writeln!(
                    out,
                    "spall_http_request_duration_seconds_bucket{{route=\"{route}\",le=\"+Inf\"}} {}",
                    h.count
                );
                let _ = writeln!(out, "spall_http_request_duration_seconds_sum{{route=\"{route}\"}} {}", h.sum_s);
                let _ = writeln!(out, "spall_http_request_duration_seconds_count{{route=\"{route}\"}} {}", h.count);
            }
            let _ = writeln!(out, "# HELP spall_diagnoses_total Diagnoses answered, by the label given.");
            let _ = writeln!(out, "# TYPE spall_diagnoses_total counter");
            for (label, n) in &m.diagnoses {
                let _ = writeln!(out, "spall_diagnoses_total{{label=\"{}\"}} {n}", escape(label));
            }
            let _ = writeln!(out, "# HELP spall_model_swaps_total Models loaded or replaced while serving.");
            let _ = writeln!(out, "# TYPE spall_model_swaps_total counter");
            let _ = writeln!(out, "spall_model_swaps_total {}", m.model_swaps);
            let _ = writeln!(out, "# HELP spall_models_rejected_total Uploaded models that failed validation.");
            let _ = writeln!(out, "# TYPE spall_models_rejected_total counter");
            let _ = writeln!(out, "spall_models_rejected_total {}", m.models_rejected);
            let _ = writeln!(out, "# HELP spall_jobs Background jobs by state.");
            let _ = writeln!(out, "# TYPE spall_jobs gauge");
            for (state, n) in &m.jobs {
                let _ = writeln!(out, "spall_jobs{{state=\"{}\"}} {n}", escape(state));
            }
            out
        })
    }
}

fn escape(value: &str) -> String {
    value.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let metrics = Metrics::default();
        metrics.record_request("POST", "/v1/diagnose", 200, Duration::from_micros(700));
        metrics.record_request("POST", "/v1/diagnose", 200, Duration::from_millis(30));
        let text = metrics.render();
        assert!(text.contains("route=\"/v1/diagnose\",le=\"0.0005\"} 0"), "{text}");
        assert!(text.contains("route=\"/v1/diagnose\",le=\"0.001\"} 1"), "{text}");
        assert!(text.contains("route=\"/v1/diagnose\",le=\"0.05\"} 2"), "{text}");
        assert!(text.contains("spall_http_request_duration_seconds_count{route=\"/v1/diagnose\"} 2"));
        assert!(text.contains("spall_http_requests_total{method=\"POST\",route=\"/v1/diagnose\",status=\"200\"} 2"));
    }

    #[test]
    fn labels_are_escaped() {
        let metrics = Metrics::default();
        metrics.record_diagnosis("a\"b");
        assert!(metrics.render().contains("label=\"a\\\"b\""));
    }
}
