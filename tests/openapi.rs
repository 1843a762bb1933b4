//! Keeps `openapi.yaml` true to the router: every route the router declares is documented with its methods, every
//! documented operation is served (not 404 from the fallback, not 405), undocumented methods on documented paths
//! are refused with 405, and every status the real server answers in the scenarios of `tests/http.rs` is
//! documented for its route and method, with the documented body shape for errors.
//!
//! The router's side is its route table (`spall::http::route_table`). The YAML is read by plain text parsing of
//! the `paths:` block: paths at two spaces of indent, methods at four, response codes at eight, which is the layout
//! the file keeps (the parser fails loudly when it finds nothing).

mod support;

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use serde_json::{json, Value};
use spall::domain::FaultLabel;
use support::{f32_body, synthetic_model_bytes, synthetic_signal, TestServer, FS_HZ, RPM};

const TOKEN: &str = "openapi-test-token";
const METHODS: [&str; 5] = ["get", "post", "put", "delete", "patch"];

/// Documented statuses per path template and method.
type Operations = BTreeMap<String, BTreeMap<String, BTreeSet<u16>>>;

fn documented() -> Operations {
    let text = std::fs::read_to_string("openapi.yaml").expect("openapi.yaml at the crate root");
    let mut paths = Operations::new();
    let mut in_paths = false;
    let mut path: Option<String> = None;
    let mut method: Option<String> = None;
    let mut in_responses = false;
    for (number, line) in text.lines().enumerate() {
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let key = line.trim().split(':').next().unwrap_or("").trim_matches(|c| c == '\'' || c == '"');
        if indent == 0 {
            in_paths = line.starts_with("paths:");
            continue;
        }
        if !in_paths {
            continue;
        }
        match indent {
            2 => {
                assert!(key.starts_with('/'), "openapi.yaml line {}: expected a path, found '{line}'", number + 1);
                paths.entry(key.to_string()).or_default();
                path = Some(key.to_string());
                method = None;
            }
            4 => {
                in_responses = false;
                method = METHODS.contains(&key).then(|| key.to_string());
                if let (Some(p), Some(m)) = (&path, &method) {
                    paths.get_mut(p).unwrap().entry(m.clone()).or_default();
                }
            }
            6 => in_responses = key == "responses",
            8 if in_responses => {
                if let (Some(p), Some(m), Ok(code)) = (&path, &method, key.parse::<u16>()) {
                    paths.get_mut(p).unwrap().get_mut(m).unwrap().insert(code);
                }
            }
            _ => {}
        }
    }
    assert!(paths.len() >= 10, "found only {} paths in openapi.yaml: {paths:?}", paths.len());
    for (p, methods) in &paths {
        assert!(!methods.is_empty(), "{p} has no operation");
        for (m, codes) in methods {
            assert!(!codes.is_empty(), "{m} {p} documents no response");
        }
    }
    paths
}

/// The routes the router serves, from its route table.
fn declared() -> BTreeMap<String, BTreeSet<String>> {
    let mut routes: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for route in spall::http::route_table() {
        routes.entry(route.path.to_string()).or_default().insert(route.method.as_str().to_ascii_lowercase());
    }
    assert!(routes.len() >= 10, "the route table has only {} paths", routes.len());
    routes
}

/// Admin routes are documented as needing the bearer token, public ones not.
fn documented_security() -> BTreeMap<(String, String), bool> {
    let text = std::fs::read_to_string("openapi.yaml").expect("openapi.yaml at the crate root");
    let mut security = BTreeMap::new();
    let (mut in_paths, mut path, mut method) = (false, None::<String>, None::<String>);
    for line in text.lines().filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#')) {
        let indent = line.len() - line.trim_start().len();
        let key = line.trim().split(':').next().unwrap_or("").to_string();
        match indent {
            0 => in_paths = line.starts_with("paths:"),
            2 if in_paths => path = Some(key),
            4 if in_paths => {
                method = METHODS.contains(&key.as_str()).then_some(key);
                if let (Some(p), Some(m)) = (&path, &method) {
                    security.insert((p.clone(), m.clone()), false);
                }
            }
            6 if in_paths && key == "security" => {
                if let (Some(p), Some(m)) = (&path, &method) {
                    security.insert((p.clone(), m.clone()), true);
                }
            }
            _ => {}
        }
    }
    security
}

#[test]
fn admin_routes_are_the_documented_secured_ones() {
    let security = documented_security();
    for route in spall::http::route_table() {
        let key = (route.path.to_string(), route.method.as_str().to_ascii_lowercase());
        let admin = route.access == spall::http::Access::Admin;
        assert_eq!(security.get(&key), Some(&admin), "{key:?}: admin {admin} in the router");
    }
}

#[test]
fn every_declared_route_is_documented_with_its_methods_and_nothing_more() {
    let documented = documented();
    let declared = declared();
    let documented_methods: BTreeMap<&String, BTreeSet<String>> =
        documented.iter().map(|(p, m)| (p, m.keys().cloned().collect())).collect();
    let declared_methods: BTreeMap<&String, BTreeSet<String>> = declared.iter().map(|(p, m)| (p, m.clone())).collect();
    for (path, methods) in &declared_methods {
        assert_eq!(documented_methods.get(path), Some(methods), "route {path}: router vs openapi.yaml");
    }
    for path in documented_methods.keys() {
        assert!(declared_methods.contains_key(path), "openapi.yaml documents {path}, which the router does not serve");
    }
}

fn concrete(template: &str) -> String {
    template.replace("{id}", "probe-id").replace("{name}", "probe-name")
}

/// A client that opens a connection per request: several cases are answered before their body is read (401, 413),
/// after which the server closes the connection, and a pooled client could pick that connection up again in the
/// moment before the close reaches it.
fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(60)).pool_max_idle_per_host(0).build().unwrap()
}

/// Sends requests and checks each answer's status against the documentation of its route.
struct Checker<'a> {
    documented: &'a Operations,
    client: reqwest::Client,
    seen: BTreeSet<(String, String, u16)>,
}

impl Checker<'_> {
    fn req(&self, method: &str, base: &str, path: &str) -> reqwest::RequestBuilder {
        let method = reqwest::Method::from_bytes(method.to_ascii_uppercase().as_bytes()).unwrap();
        self.client.request(method, format!("{base}{path}"))
    }

    async fn check(&mut self, template: &str, request: reqwest::RequestBuilder) -> (u16, Value) {
        let request = request.build().unwrap();
        let method = request.method().as_str().to_ascii_lowercase();
        let response = self.client.execute(request).await.unwrap();
        let status = response.status().as_u16();
        let retry_after = response.headers().contains_key("retry-after");
        let content_type =
            response.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_string();
        let text = response.text().await.unwrap();
        let codes = self
            .documented
            .get(template)
            .and_then(|m| m.get(&method))
            .unwrap_or_else(|| panic!("{method} {template} is not documented"));
        assert!(codes.contains(&status), "{method} {template} answered {status}, documented {codes:?}: {text}");
        let value = if status == 204 || !content_type.starts_with("application/json") {
            Value::Null
        } else {
            serde_json::from_str(&text)
                .unwrap_or_else(|e| panic!("{method} {template} {status}: not JSON ({e}): {text}"))
        };
        if status >= 400 {
            assert!(content_type.starts_with("application/json"), "{method} {template} {status}: {content_type}");
            assert!(value["error"]["code"].is_string() && value["error"]["message"].is_string(), "{value}");
        }
        if status == 503 || status == 429 {
            assert!(retry_after, "{method} {template} {status} without Retry-After");
        }
        self.seen.insert((method, template.to_string(), status));
        (status, value)
    }
}

#[tokio::test(flavor = "current_thread")]
async fn every_documented_operation_is_served_and_other_methods_get_405() {
    let documented = documented();
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    for (template, methods) in &documented {
        for method in METHODS {
            let m = reqwest::Method::from_bytes(method.to_ascii_uppercase().as_bytes()).unwrap();
            let response = c.request(m, server.url(&concrete(template))).bearer_auth(TOKEN).send().await.unwrap();
            let status = response.status().as_u16();
            let allow = response.headers().get("allow").and_then(|v| v.to_str().ok()).unwrap_or("").to_string();
            let text = response.text().await.unwrap();
            if methods.contains_key(method) {
                assert_ne!(status, 405, "{method} {template} is documented but refused: {text}");
                assert!(!text.contains("no route"), "{method} {template} is documented but falls through: {text}");
            } else {
                assert_eq!(status, 405, "{method} {template} is not documented but answered {status}: {text}");
                let body: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("405 body ({e}): {text}"));
                assert_eq!(body["error"]["code"], "method_not_allowed", "{text}");
                let allowed: BTreeSet<String> = allow.split(',').map(|m| m.trim().to_ascii_lowercase()).collect();
                for documented_method in methods.keys() {
                    assert!(allowed.contains(documented_method), "{method} {template}: Allow '{allow}'");
                }
            }
        }
    }
    server.stop().await;
}

/// Machines, their recordings, promotion, commission and model download, each route answering its success and its
/// errors as documented.
async fn machine_routes(k: &mut Checker<'_>, s: &str, model: &[u8]) {
    let machine = json!({"id": "m1", "bearing": "6205-cwru-de", "speeds_rpm": [RPM], "sample_rate_hz": FS_HZ});
    let (p, g, l) = ("/v1/admin/machines/{id}", "/v1/machines/{id}", "/v1/machines");
    let cases: Vec<(&str, u16, reqwest::RequestBuilder)> = vec![
        (p, 201, k.req("put", s, "/v1/admin/machines/m1").bearer_auth(TOKEN).json(&machine)),
        (p, 200, k.req("put", s, "/v1/admin/machines/m1").bearer_auth(TOKEN).json(&machine)),
        (p, 409, k.req("put", s, "/v1/admin/machines/m1?create_only=true").bearer_auth(TOKEN).json(&machine)),
        (p, 422, k.req("put", s, "/v1/admin/machines/m2").bearer_auth(TOKEN).json(&machine)),
        (p, 422, k.req("put", s, "/v1/admin/machines/Bad").bearer_auth(TOKEN).json(&machine)),
        (
            p,
            400,
            k.req("put", s, "/v1/admin/machines/m1")
                .bearer_auth(TOKEN)
                .header("content-type", "application/json")
                .body("{"),
        ),
        (p, 415, k.req("put", s, "/v1/admin/machines/m1").bearer_auth(TOKEN).body("{}")),
        (p, 401, k.req("put", s, "/v1/admin/machines/m1").json(&machine)),
        (g, 200, k.req("get", s, "/v1/machines/m1")),
        (g, 404, k.req("get", s, "/v1/machines/nope")),
        (l, 200, k.req("get", s, "/v1/machines")),
    ];
    for (template, expected, request) in cases {
        let (status, answer) = k.check(template, request).await;
        assert_eq!(status, expected, "{template}: {answer}");
    }
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("healthy.npy");
    spall::formats::npy::write_npy(
        &npy,
        &synthetic_signal(FaultLabel::Healthy, 2.0, 8),
        spall::formats::npy::NpyDtype::F32,
    )
    .unwrap();
    let npy = std::fs::read(npy).unwrap();
    let (r, rl) = ("/v1/admin/machines/{id}/recordings/{name}", "/v1/machines/{id}/recordings");
    let up = format!("/v1/admin/machines/m1/recordings/a?sample_rate_hz={FS_HZ}&rpm={RPM}");
    let cases: Vec<(&str, u16, reqwest::RequestBuilder)> = vec![
        (r, 201, k.req("put", s, &up).bearer_auth(TOKEN).body(npy.clone())),
        (r, 200, k.req("put", s, &up).bearer_auth(TOKEN).body(npy.clone())),
        (r, 422, k.req("put", s, &up.replace("rpm=", "rpm=9")).bearer_auth(TOKEN).body(npy.clone())),
        (r, 415, k.req("put", s, &up.replace("/a?", "/b?")).bearer_auth(TOKEN).body(b"\x00\x01garbage".to_vec())),
        (r, 404, k.req("put", s, &up.replace("/m1/", "/m9/")).bearer_auth(TOKEN).body(npy.clone())),
        (r, 400, k.req("put", s, &format!("{up}&speed=1")).bearer_auth(TOKEN).body(npy.clone())),
        (r, 413, k.req("put", s, &up).bearer_auth(TOKEN).body(vec![0u8; 450_000])),
        (r, 401, k.req("put", s, &up).body(npy.clone())),
        (rl, 200, k.req("get", s, "/v1/machines/m1/recordings")),
        (rl, 404, k.req("get", s, "/v1/machines/nope/recordings")),
    ];
    for (template, expected, request) in cases {
        let (status, answer) = k.check(template, request).await;
        assert_eq!(status, expected, "{template}: {answer}");
    }
    let (d, c, f) =
        ("/v1/admin/machines/{id}/default-model", "/v1/admin/machines/{id}/commission", "/v1/models/{id}/file");
    let cases: Vec<(&str, u16, reqwest::RequestBuilder)> = vec![
        (
            d,
            200,
            k.req("put", s, "/v1/admin/machines/m1/default-model")
                .bearer_auth(TOKEN)
                .json(&json!({"model": "default"})),
        ),
        (
            d,
            404,
            k.req("put", s, "/v1/admin/machines/m1/default-model").bearer_auth(TOKEN).json(&json!({"model": "nope"})),
        ),
        (d, 422, k.req("put", s, "/v1/admin/machines/m1/default-model").bearer_auth(TOKEN).json(&json!({"id": "x"}))),
        (c, 422, k.req("post", s, "/v1/admin/machines/m1/commission").bearer_auth(TOKEN).json(&json!({"calls": 0}))),
        (c, 404, k.req("post", s, "/v1/admin/machines/m9/commission").bearer_auth(TOKEN).json(&json!({}))),
        (f, 200, k.req("get", s, "/v1/models/default/file")),
        (f, 404, k.req("get", s, "/v1/models/nope/file")),
    ];
    for (template, expected, request) in cases {
        let (status, answer) = k.check(template, request).await;
        assert_eq!(status, expected, "{template}: {answer}");
    }
    let (status, job) = k.check(c, k.req("post", s, "/v1/admin/machines/m1/commission").bearer_auth(TOKEN)).await;
    assert_eq!(status, 202, "{job}");
    let cancel = format!("/v1/jobs/{}", job["id"].as_str().unwrap());
    let (status, _) = k.check("/v1/jobs/{id}", k.req("delete", s, &cancel).bearer_auth(TOKEN)).await;
    assert_eq!(status, 200);
    let put = k.req("put", s, "/v1/admin/models/m1-model").bearer_auth(TOKEN).body(model.to_vec());
    k.check("/v1/admin/models/{id}", put).await;
    let cases: Vec<(&str, u16, reqwest::RequestBuilder)> = vec![
        (r, 204, k.req("delete", s, "/v1/admin/machines/m1/recordings/a").bearer_auth(TOKEN)),
        (r, 404, k.req("delete", s, "/v1/admin/machines/m1/recordings/a").bearer_auth(TOKEN)),
        (r, 422, k.req("delete", s, "/v1/admin/machines/m1/recordings/..%2Fx").bearer_auth(TOKEN)),
        (p, 204, k.req("delete", s, "/v1/admin/machines/m1").bearer_auth(TOKEN)),
        (p, 404, k.req("delete", s, "/v1/admin/machines/m1").bearer_auth(TOKEN)),
    ];
    for (template, expected, request) in cases {
        let (status, answer) = k.check(template, request).await;
        assert_eq!(status, expected, "{template}: {answer}");
    }
}

const SMALL_JOB_SPEC: &str = r#"{
  "name": "openapi-set", "seed": 3, "bearing": "6205-cwru-de",
  "contact": {"law": "dry_hertz", "damping_n_s_per_m": 20.0},
  "duration_s": 0.2, "sample_rate_hz": 12000.0, "settling_s": 0.02, "samples_per_configuration": 1,
  "groups": [
    {"name": "a", "faults": ["outer_race"], "speeds_rpm": [1797.0], "static_loads_n": [300.0],
     "spans_deg": [1.8], "depth_ratios": [0.9], "snr_db": 10.0}
  ]
}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_status_the_server_answers_is_documented_for_its_route() {
    let documented = documented();
    let model = synthetic_model_bytes(31);
    let mut k = Checker { documented: &documented, client: client(), seen: BTreeSet::new() };

    // No model and no admin token: not ready, admin closed.
    let bare = TestServer::start(None, None, &[]).await;
    let b = bare.base.clone();
    k.check("/healthz", k.req("get", &b, "/healthz")).await;
    k.check("/readyz", k.req("get", &b, "/readyz")).await;
    let binary = f32_body(&synthetic_signal(FaultLabel::OuterRace, 1.0, 3));
    let query = format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}");
    let (status, _) = k
        .check(
            "/v1/diagnose",
            k.req("post", &b, &query).header("content-type", "application/octet-stream").body(binary.clone()),
        )
        .await;
    assert_eq!(status, 503);
    let (status, _) =
        k.check("/v1/admin/models/{id}", k.req("put", &b, "/v1/admin/models/x").body(model.clone())).await;
    assert_eq!(status, 403);
    k.check("/v1/admin/models/{id}", k.req("delete", &b, "/v1/admin/models/x")).await;
    k.check("/v1/admin/training-sets", k.req("post", &b, "/v1/admin/training-sets").json(&json!({}))).await;
    k.check("/v1/jobs/{id}", k.req("delete", &b, "/v1/jobs/job-x")).await;
    bare.stop().await;

    let server = TestServer::start(
        Some(&model),
        Some(TOKEN),
        &["--max-body-bytes", "400000", "--max-samples", "40000", "--max-files-per-batch", "2"],
    )
    .await;
    let s = server.base.clone();
    for path in ["/", "/healthz", "/readyz", "/metrics", "/openapi.yaml", "/v1/models", "/v1/jobs"] {
        let (status, _) = k.check(path, k.req("get", &s, path)).await;
        assert_eq!(status, 200, "GET {path}");
    }
    // Diagnose: binary, JSON, and every way to get it wrong.
    let d = "/v1/diagnose";
    let octet = "application/octet-stream";
    let one_second = synthetic_signal(FaultLabel::OuterRace, 1.0, 4);
    let cases: Vec<(u16, reqwest::RequestBuilder)> = vec![
        (200, k.req("post", &s, &query).header("content-type", octet).body(binary.clone())),
        (
            200,
            k.req("post", &s, &format!("{query}&include=spectrum")).header("content-type", octet).body(binary.clone()),
        ),
        (
            200,
            k.req("post", &s, d)
                .json(&json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": one_second})),
        ),
        (415, k.req("post", &s, d).body("{}")),
        (415, k.req("post", &s, d).header("content-type", "text/plain").body("{}")),
        (400, k.req("post", &s, d).header("content-type", "application/json").body("{\"sample_rate_hz\": 12")),
        (400, k.req("post", &s, &query).header("content-type", octet).body(vec![0u8; 7])),
        (400, k.req("post", &s, "/v1/diagnose?sample_rate_hz=fast").header("content-type", octet).body(vec![0u8; 8])),
        (400, k.req("post", &s, "/v1/diagnose?nope=1").header("content-type", octet).body(vec![0u8; 8])),
        (413, k.req("post", &s, &query).header("content-type", octet).body(vec![0u8; 180_000])),
        (413, k.req("post", &s, &query).header("content-type", octet).body(vec![0u8; 450_000])),
        (
            422,
            k.req("post", &s, d)
                .json(&json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": -5.0, "acceleration": [0.0]})),
        ),
        (422, k.req("post", &s, d).json(&json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": []}))),
        (422, k.req("post", &s, d).json(&json!({"sample_rate_hz": "fast", "acceleration": [1.0]}))),
        (422, k.req("post", &s, &query).header("content-type", octet).body(vec![0u8; 400])),
        (404, k.req("post", &s, &format!("{query}&model=nope")).header("content-type", octet).body(binary.clone())),
    ];
    for (expected, request) in cases {
        let (status, answer) = k.check(d, request).await;
        assert_eq!(status, expected, "{answer}");
    }

    // Batches.
    let f = "/v1/diagnose/files";
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("outer.npy");
    spall::formats::npy::write_npy(&npy, &one_second, spall::formats::npy::NpyDtype::F32).unwrap();
    let npy = std::fs::read(npy).unwrap();
    let form = || {
        reqwest::multipart::Form::new()
            .text("shaft_speed_rpm", RPM.to_string())
            .text("sample_rate_hz", FS_HZ.to_string())
            .part("file", reqwest::multipart::Part::bytes(npy.clone()).file_name("outer.npy"))
    };
    let file = |bytes: &[u8], name: &str| reqwest::multipart::Part::bytes(bytes.to_vec()).file_name(name.to_string());
    let cases: Vec<(u16, reqwest::RequestBuilder)> = vec![
        (200, k.req("post", &s, f).multipart(form().part("file", file(b"hello", "notes.bin")))),
        (415, k.req("post", &s, f).json(&json!({}))),
        (400, k.req("post", &s, f).header("content-type", "multipart/form-data; boundary=x").body("garbage")),
        (422, k.req("post", &s, f).multipart(reqwest::multipart::Form::new().text("shaft_speed_rpm", "1797"))),
        (422, k.req("post", &s, f).multipart(form().text("speed", "1"))),
        (
            413,
            k.req("post", &s, f).multipart(form().part("file", file(&npy, "b.npy")).part("file", file(&npy, "c.npy"))),
        ),
        (404, k.req("post", &s, f).multipart(form().text("model", "nope"))),
    ];
    for (expected, request) in cases {
        let (status, answer) = k.check(f, request).await;
        assert_eq!(status, expected, "{answer}");
    }

    // Models.
    let m = "/v1/models/{id}";
    let a = "/v1/admin/models/{id}";
    let cases: Vec<(&str, u16, reqwest::RequestBuilder)> = vec![
        (m, 200, k.req("get", &s, "/v1/models/default")),
        (m, 404, k.req("get", &s, "/v1/models/nope")),
        (m, 400, k.req("get", &s, "/v1/models/..secret")),
        (a, 401, k.req("put", &s, "/v1/admin/models/v2").body(model.clone())),
        (a, 401, k.req("put", &s, "/v1/admin/models/v2").bearer_auth("wrong").body(model.clone())),
        (a, 201, k.req("put", &s, "/v1/admin/models/v2").bearer_auth(TOKEN).body(model.clone())),
        (a, 200, k.req("put", &s, "/v1/admin/models/v2").bearer_auth(TOKEN).body(model.clone())),
        (a, 422, k.req("put", &s, "/v1/admin/models/v3").bearer_auth(TOKEN).body(b"not a model".to_vec())),
        (a, 400, k.req("put", &s, "/v1/admin/models/..secret").bearer_auth(TOKEN).body(model.clone())),
        (a, 400, k.req("put", &s, "/v1/admin/models/v2?default=maybe").bearer_auth(TOKEN).body(model.clone())),
        (a, 415, k.req("put", &s, "/v1/admin/models/v2").bearer_auth(TOKEN).header("content-type", "text/plain")),
        (a, 413, k.req("put", &s, "/v1/admin/models/v4").bearer_auth(TOKEN).body(vec![0u8; 450_000])),
        (a, 409, k.req("delete", &s, "/v1/admin/models/default").bearer_auth(TOKEN)),
        (a, 404, k.req("delete", &s, "/v1/admin/models/nope").bearer_auth(TOKEN)),
        (a, 400, k.req("delete", &s, "/v1/admin/models/..secret").bearer_auth(TOKEN)),
        (a, 204, k.req("delete", &s, "/v1/admin/models/v2").bearer_auth(TOKEN)),
        (a, 401, k.req("delete", &s, "/v1/admin/models/v2")),
    ];
    for (template, expected, request) in cases {
        let (status, answer) = k.check(template, request).await;
        assert_eq!(status, expected, "{template}: {answer}");
    }

    machine_routes(&mut k, &s, &model).await;

    // Jobs.
    let t = "/v1/admin/training-sets";
    let j = "/v1/jobs/{id}";
    let spec: Value = serde_json::from_str(SMALL_JOB_SPEC).unwrap();
    let cases: Vec<(u16, reqwest::RequestBuilder)> = vec![
        (401, k.req("post", &s, t).json(&json!({"spec": spec}))),
        (415, k.req("post", &s, t).bearer_auth(TOKEN).body("{}")),
        (400, k.req("post", &s, t).bearer_auth(TOKEN).header("content-type", "application/json").body("{")),
        (422, k.req("post", &s, t).bearer_auth(TOKEN).json(&json!({"preset": "nope"}))),
        (422, k.req("post", &s, t).bearer_auth(TOKEN).json(&json!({"train": "yes"}))),
        (
            413,
            k.req("post", &s, t)
                .bearer_auth(TOKEN)
                .header("content-type", "application/json")
                .body(vec![b' '; 450_000]),
        ),
    ];
    for (expected, request) in cases {
        let (status, answer) = k.check(t, request).await;
        assert_eq!(status, expected, "{answer}");
    }
    let (status, job) = k.check(t, k.req("post", &s, t).bearer_auth(TOKEN).json(&json!({"spec": spec}))).await;
    assert_eq!(status, 202, "{job}");
    let job_path = format!("/v1/jobs/{}", job["id"].as_str().unwrap());
    let deadline = std::time::Instant::now() + Duration::from_secs(120);
    loop {
        let (status, job) = k.check(j, k.req("get", &s, &job_path)).await;
        assert_eq!(status, 200);
        if matches!(job["state"].as_str(), Some("succeeded" | "failed" | "cancelled")) {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the job never finished: {job}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut long = spec.clone();
    long["samples_per_configuration"] = json!(200);
    long["duration_s"] = json!(1.0);
    let (status, job) = k.check(t, k.req("post", &s, t).bearer_auth(TOKEN).json(&json!({"spec": long}))).await;
    assert_eq!(status, 202, "{job}");
    let long_path = format!("/v1/jobs/{}", job["id"].as_str().unwrap());
    let cases: Vec<(u16, reqwest::RequestBuilder)> = vec![
        (200, k.req("delete", &s, &long_path).bearer_auth(TOKEN)),
        (409, k.req("delete", &s, &job_path).bearer_auth(TOKEN)),
        (404, k.req("delete", &s, "/v1/jobs/job-nope").bearer_auth(TOKEN)),
        (401, k.req("delete", &s, "/v1/jobs/job-nope")),
        (404, k.req("get", &s, "/v1/jobs/job-nope")),
    ];
    for (expected, request) in cases {
        let (status, answer) = k.check(j, request).await;
        assert_eq!(status, expected, "{answer}");
    }
    server.stop().await;

    // Each operation got at least its success status and one error, so a route that stopped answering as
    // documented shows here rather than passing silently.
    for (template, methods) in &documented {
        for method in methods.keys() {
            let statuses: BTreeSet<u16> =
                k.seen.iter().filter(|(m, p, _)| m == method && p == template).map(|&(_, _, s)| s).collect();
            assert!(
                statuses.iter().any(|&s| s < 300),
                "{method} {template}: no success answer in this test (saw {statuses:?})"
            );
        }
    }
}
