//! Hostile requests against the real service on port 0, each one a failure the service once had: impossible
//! operating points, slow and lying connections, shutdown with a half-sent request, scratch files and partial jobs
//! after kill -9, repeated deletes, server paths in training specs, undecodable paths and headers, the auth
//! scheme's case, batches bypassing the diagnosis limit, models whose reference signal would not fit in memory.
//! Every 4xx here must be the service's JSON error body. Raw TCP (tokio) where reqwest cannot send the request.

mod support;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use spall::domain::FaultLabel;
use support::{
    f32_body, job_finished, json_of, synthetic_model_bytes, synthetic_signal, wait_for_job, TestServer, FS_HZ, RPM,
};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const TOKEN: &str = "hostile-admin-token";

fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(60)).build().unwrap()
}

/// A 4xx with the service's error body naming `field`.
fn assert_invalid(status: u16, body: &Value, field: &str) {
    assert_eq!(status, 422, "{body}");
    assert_eq!(body["error"]["code"], "invalid_value", "{body}");
    assert_eq!(body["error"]["field"], field, "{body}");
    assert!(body["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{body}");
}

fn host(server: &TestServer) -> String {
    server.base.trim_start_matches("http://").to_string()
}

/// Write `request`, then read what the server answers until it closes the connection (or `wait` passes).
async fn raw_exchange(addr: &str, request: &[u8], wait: Duration) -> (String, bool) {
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream.write_all(request).await.unwrap();
    read_until_closed(&mut stream, wait).await
}

/// Everything the server sends until it closes (`true`), or what came before `wait` passed (`false`).
async fn read_until_closed(stream: &mut TcpStream, wait: Duration) -> (String, bool) {
    let mut answer = Vec::new();
    let mut buf = [0u8; 8192];
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return (String::from_utf8_lossy(&answer).into_owned(), true),
            Ok(Ok(n)) => answer.extend_from_slice(&buf[..n]),
            Err(_) => return (String::from_utf8_lossy(&answer).into_owned(), false),
        }
    }
}

/// The status and JSON body of a raw HTTP/1.1 answer.
fn parse_answer(answer: &str) -> (u16, Value) {
    let (head, body) = answer.split_once("\r\n\r\n").unwrap_or_else(|| panic!("no head in {answer:?}"));
    let status = head.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("{head}"));
    assert!(head.to_ascii_lowercase().contains("content-type: application/json"), "{head}");
    let value = serde_json::from_str(body).unwrap_or_else(|e| panic!("{status}: body not JSON ({e}): {body:?}"));
    (status, value)
}

fn npy_bytes(samples: &[f64]) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.npy");
    spall::formats::npy::write_npy(&path, samples, spall::formats::npy::NpyDtype::F32).unwrap();
    std::fs::read(path).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn impossible_operating_points_are_422_naming_the_field_on_every_route() {
    let server = TestServer::start(Some(&synthetic_model_bytes(41)), None, &[]).await;
    let c = client();
    let samples = synthetic_signal(FaultLabel::OuterRace, 1.0, 5);
    let binary = f32_body(&samples);
    let cases = [
        ("1e-8", "1797", "sample_rate_hz"),
        ("12000", "5e-324", "shaft_speed_rpm"),
        ("1e-300", "1797", "sample_rate_hz"),
        ("12000", "1e-12", "shaft_speed_rpm"),
    ];
    for (rate, rpm, field) in cases {
        let url = server.url(&format!("/v1/diagnose?sample_rate_hz={rate}&shaft_speed_rpm={rpm}"));
        let response = c.post(url).header("content-type", "application/octet-stream").body(binary.clone()).send();
        let (status, body) = json_of(response.await.unwrap()).await;
        assert_invalid(status, &body, field);

        let (rate_value, rpm_value): (f64, f64) = (rate.parse().unwrap(), rpm.parse().unwrap());
        let request = json!({"sample_rate_hz": rate_value, "shaft_speed_rpm": rpm_value, "acceleration": &samples});
        let (status, body) = json_of(c.post(server.url("/v1/diagnose")).json(&request).send().await.unwrap()).await;
        assert_invalid(status, &body, field);

        let form = reqwest::multipart::Form::new()
            .text("sample_rate_hz", rate)
            .text("shaft_speed_rpm", rpm)
            .part("file", reqwest::multipart::Part::bytes(npy_bytes(&samples)).file_name("r.npy"));
        let response = c.post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
        let (status, body) = json_of(response).await;
        assert_invalid(status, &body, field);
    }
    // In hertz the field is the one the caller used.
    let url = server.url("/v1/diagnose?sample_rate_hz=12000&shaft_speed_hz=1e-14");
    let response = c.post(url).header("content-type", "application/octet-stream").body(binary.clone()).send();
    let (status, body) = json_of(response.await.unwrap()).await;
    assert_invalid(status, &body, "shaft_speed_hz");
    // The same record at a possible point is diagnosed.
    let url = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let response = c.post(url).header("content-type", "application/octet-stream").body(binary).send();
    assert_eq!(response.await.unwrap().status(), 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_file_and_a_form_field_that_disagree_are_refused_for_that_file() {
    let server = TestServer::start(Some(&synthetic_model_bytes(42)), None, &[]).await;
    let samples = synthetic_signal(FaultLabel::Healthy, 1.0, 6);
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("r.wav");
    spall::formats::wav::write_wav_f32(&wav, &samples, spall::domain::SampleRate::new(FS_HZ).unwrap()).unwrap();
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", "48000")
        .text("shaft_speed_rpm", RPM.to_string())
        .part("file", reqwest::multipart::Part::bytes(std::fs::read(&wav).unwrap()).file_name("r.wav"));
    let response = client().post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let (status, body) = json_of(response).await;
    assert_eq!(status, 200, "{body}");
    let error = &body["results"][0]["error"];
    assert_eq!((error["code"].as_str(), error["field"].as_str()), (Some("invalid_value"), Some("sample_rate_hz")));
    let message = error["message"].as_str().unwrap();
    assert!(message.contains("12000") && message.contains("48000"), "{message}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_idle_and_lying_connections_are_closed_or_refused_in_time() {
    let server = TestServer::start(
        Some(&synthetic_model_bytes(43)),
        None,
        &[
            "--header-timeout-s",
            "1",
            "--body-timeout-s",
            "1",
            "--min-body-rate",
            "100000",
            "--max-body-bytes",
            "1000000",
        ],
    )
    .await;
    let addr = host(&server);
    let wait = Duration::from_secs(5);
    // Nothing sent, half a request line, half the headers: closed by the header timeout, with nothing answered.
    for partial in [&b""[..], b"POST /v1/diagnose HTT", b"GET /healthz HTTP/1.1\r\nHost: x\r\n"] {
        let started = Instant::now();
        let (answer, closed) = raw_exchange(&addr, partial, wait).await;
        assert!(closed, "{partial:?} still open after {wait:?}");
        assert!(started.elapsed() >= Duration::from_millis(900), "closed too early");
        assert!(answer.is_empty() || answer.starts_with("HTTP/1.1 408"), "{answer}");
    }
    // An idle keep-alive connection after a full request and its answer.
    let mut stream = TcpStream::connect(&addr).await.unwrap();
    stream.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await.unwrap();
    let (answer, closed) = read_until_closed(&mut stream, wait).await;
    assert!(closed && answer.starts_with("HTTP/1.1 200"), "{answer}");
    // Part of a body, then nothing: 408 with the JSON error, and the connection closes.
    let head = "POST /v1/diagnose?sample_rate_hz=12000&shaft_speed_rpm=1797 HTTP/1.1\r\nHost: x\r\n\
                content-type: application/octet-stream\r\ncontent-length: 48000\r\n\r\n";
    let mut request = head.as_bytes().to_vec();
    request.extend_from_slice(&[0u8; 400]);
    let (answer, closed) = raw_exchange(&addr, &request, wait).await;
    assert!(closed, "{answer}");
    let (status, body) = parse_answer(&answer);
    assert_eq!((status, body["error"]["code"].as_str()), (408, Some("request_timeout")), "{body}");
    // A lying Content-Length far over the limit: 413 at once, nothing of the body read.
    let started = Instant::now();
    let lie = "POST /v1/diagnose?sample_rate_hz=12000&shaft_speed_rpm=1797 HTTP/1.1\r\nHost: x\r\n\
               content-type: application/octet-stream\r\ncontent-length: 100000000000\r\n\r\n";
    let (answer, _) = raw_exchange(&addr, lie.as_bytes(), Duration::from_secs(3)).await;
    let (status, body) = parse_answer(&answer);
    assert_eq!((status, body["error"]["code"].as_str()), (413, Some("too_large")), "{body}");
    assert!(started.elapsed() < Duration::from_millis(900), "413 took {:?}", started.elapsed());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn undecodable_paths_and_headers_get_the_json_error_body() {
    let server = TestServer::start(None, None, &[]).await;
    let (status, body) = json_of(client().get(server.url("/v1/models/%FF")).send().await.unwrap()).await;
    assert_eq!((status, body["error"]["code"].as_str()), (400, Some("malformed_request")), "{body}");
    let (status, body) = json_of(client().get(server.url("/v1/jobs/%FF%FE")).send().await.unwrap()).await;
    assert_eq!(status, 400, "{body}");
    let addr = host(&server);
    let requests = [
        "POST /v1/diagnose HTTP/1.1\r\nHost: x\r\nContent-Length: -4\r\n\r\n",
        "GET /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n",
        "GET /he lthz HTTP/1.1\r\nHost: x\r\n\r\n",
        "GET /healthz HTTP/1.1\r\nBad Header: x\r\n\r\n",
    ];
    for request in requests {
        let (answer, closed) = raw_exchange(&addr, request.as_bytes(), Duration::from_secs(5)).await;
        assert!(closed, "{request:?}: {answer}");
        let (status, body) = parse_answer(&answer);
        assert_eq!((status, body["error"]["code"].as_str()), (400, Some("malformed_request")), "{request:?}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bearer_scheme_is_case_insensitive() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    for scheme in ["Bearer", "bearer", "BEARER", "bEaReR"] {
        let response =
            c.delete(server.url("/v1/admin/models/nope")).header("authorization", format!("{scheme} {TOKEN}")).send();
        let (status, body) = json_of(response.await.unwrap()).await;
        assert_eq!(status, 404, "{scheme}: {body}");
    }
    let response = c.delete(server.url("/v1/admin/models/nope")).header("authorization", format!("Basic {TOKEN}"));
    let (status, _) = json_of(response.send().await.unwrap()).await;
    assert_eq!(status, 401);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_file_bigger_than_the_whole_scratch_space_is_413() {
    let server = TestServer::start(Some(&synthetic_model_bytes(44)), None, &["--upload-space-bytes", "131072"]).await;
    let big = npy_bytes(&synthetic_signal(FaultLabel::Healthy, 4.0, 7));
    assert!(big.len() > 131_072);
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", FS_HZ.to_string())
        .text("shaft_speed_rpm", RPM.to_string())
        .part("file", reqwest::multipart::Part::bytes(big).file_name("big.npy"));
    let response = client().post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let (status, body) = json_of(response).await;
    assert_eq!((status, body["error"]["code"].as_str()), (413, Some("too_large")), "{body}");
    assert!(body["error"]["message"].as_str().unwrap().contains("SPALL_UPLOAD_SPACE_BYTES"), "{body}");
    // What fits still works.
    let small = npy_bytes(&synthetic_signal(FaultLabel::Healthy, 1.0, 8));
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", FS_HZ.to_string())
        .text("shaft_speed_rpm", RPM.to_string())
        .part("file", reqwest::multipart::Part::bytes(small).file_name("small.npy"));
    let response = client().post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let (status, body) = json_of(response).await;
    assert_eq!(status, 200, "{body}");
    assert!(body["results"][0]["diagnosis"].is_object(), "{body}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn scratch_and_temporary_files_of_a_killed_process_are_removed_at_start() {
    let models = tempfile::tempdir().unwrap();
    let data = tempfile::tempdir().unwrap();
    std::fs::write(models.path().join("default.spall"), synthetic_model_bytes(45)).unwrap();
    let uploads = data.path().join("uploads");
    std::fs::create_dir_all(&uploads).unwrap();
    let leftovers = [
        uploads.join("upload-a1B2c3"),
        models.path().join(".DEFAULT.tmp-17-0"),
        models.path().join(".default.spall.tmp-17-1"),
        data.path().join("jobs/.job-x.json.tmp-17-2"),
    ];
    std::fs::create_dir_all(data.path().join("jobs")).unwrap();
    let long_ago = std::time::SystemTime::now() - Duration::from_secs(3600);
    for path in &leftovers {
        std::fs::write(path, b"partial").unwrap();
        std::fs::File::options().write(true).open(path).unwrap().set_modified(long_ago).unwrap();
    }
    let server = TestServer::start_in(models, data, None, &[]).await;
    for path in &leftovers {
        assert!(!path.exists(), "{} is still there", path.display());
    }
    assert!(server.models_dir.path().join("default.spall").exists());
    assert_eq!(client().get(server.url("/readyz")).send().await.unwrap().status(), 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn deleting_the_same_model_again_and_again_keeps_every_copy() {
    let model = synthetic_model_bytes(46);
    let server = TestServer::start(Some(&model), Some(TOKEN), &[]).await;
    let c = client();
    for _ in 0..10 {
        let put = c.put(server.url("/v1/admin/models/dup")).bearer_auth(TOKEN).body(model.clone()).send();
        assert_eq!(put.await.unwrap().status(), 201);
        let delete = c.delete(server.url("/v1/admin/models/dup")).bearer_auth(TOKEN).send();
        assert_eq!(delete.await.unwrap().status(), 204);
    }
    let aside = std::fs::read_dir(server.models_dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("dup.spall.unloaded-"))
        .count();
    assert_eq!(aside, 10);
    server.stop().await;
}

const SMALL_SPEC: &str = r#"{
  "name": "hostile-set", "seed": 3, "bearing": "6205-cwru-de",
  "contact": {"law": "dry_hertz", "damping_n_s_per_m": 20.0},
  "duration_s": 0.2, "sample_rate_hz": 12000.0, "settling_s": 0.02, "samples_per_configuration": 1,
  "groups": [
    {"name": "a", "faults": ["outer_race"], "speeds_rpm": [1797.0], "static_loads_n": [300.0],
     "spans_deg": [1.8], "depth_ratios": [0.9], "snr_db": 10.0, "healthy_rms_ratio": 0.5, "healthy_samples": 1}
  ]
}"#;

fn spec_with_healthy(file: &str) -> Value {
    let mut spec: Value = serde_json::from_str(SMALL_SPEC).unwrap();
    spec["healthy"] = json!([{"file": file, "sample_rate_hz": 12000.0, "rpm": 1797.0}]);
    spec
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn training_specs_cannot_name_server_paths() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    let url = server.url("/v1/admin/training-sets");
    let mut messages = Vec::new();
    for file in ["/etc/passwd", "/nonexistent", "../../etc/passwd", "recordings/../../x.mat", "./a.mat"] {
        let request = json!({"spec": spec_with_healthy(file)});
        let (status, body) = json_of(c.post(&url).bearer_auth(TOKEN).json(&request).send().await.unwrap()).await;
        assert_invalid(status, &body, "spec.healthy[0].file");
        messages.push(body["error"]["message"].as_str().unwrap().to_string());
    }
    assert!(messages.windows(2).all(|w| w[0] == w[1]), "the message depends on the path: {messages:?}");
    // The shipped preset names its healthy record by file name, which names nothing the service reads.
    let response = c.post(&url).bearer_auth(TOKEN).json(&json!({"preset": "cwru-de"})).send().await.unwrap();
    let (status, body) = json_of(response).await;
    assert_invalid(status, &body, "preset");
    let (status, body) =
        json_of(c.post(&url).bearer_auth(TOKEN).json(&json!({"preset": "cwru-de", "calls": 0})).send().await.unwrap())
            .await;
    assert_invalid(status, &body, "calls");

    // A recording uploaded to a machine is what a spec names; one the machine does not have is a 422 at once.
    let machine = json!({"id": "machine-7", "bearing": "6205-cwru-de", "speeds_rpm": [1797], "sample_rate_hz": 12000});
    let put = c.put(server.url("/v1/admin/machines/machine-7")).bearer_auth(TOKEN).json(&machine);
    assert_eq!(put.send().await.unwrap().status(), 201);
    let request = json!({"spec": spec_with_healthy("machine-7/missing")});
    let (status, body) = json_of(c.post(&url).bearer_auth(TOKEN).json(&request).send().await.unwrap()).await;
    assert_invalid(status, &body, "spec.healthy[0].file");
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("ok.npy");
    let healthy = synthetic_signal(FaultLabel::Healthy, 2.0, 9);
    spall::formats::npy::write_npy(&npy, &healthy, spall::formats::npy::NpyDtype::F64).unwrap();
    let upload = c.put(server.url("/v1/admin/machines/machine-7/recordings/ok?sample_rate_hz=12000&rpm=1797"));
    let response = upload.bearer_auth(TOKEN).body(std::fs::read(&npy).unwrap()).send().await.unwrap();
    assert_eq!(response.status(), 201);
    // With the recording there the job succeeds, and its result names the set by relative path.
    let request = json!({"spec": spec_with_healthy("machine-7/ok")});
    let response = c.post(&url).bearer_auth(TOKEN).json(&request).send().await.unwrap();
    let location = response.headers()["location"].to_str().unwrap().to_string();
    let job = wait_for_job(&c, &server.url(&location), Duration::from_secs(120), job_finished).await;
    assert_eq!(job["state"], "succeeded", "{job}");
    let manifest = job["result"]["manifest"].as_str().unwrap();
    assert!(Path::new(manifest).is_relative() && manifest.starts_with("jobs/"), "{job}");
    assert!(server.data_dir.path().join(manifest).is_file());
    // No record shows where the server keeps its files.
    let listing = c.get(server.url("/v1/jobs")).send().await.unwrap().text().await.unwrap();
    let data_dir = server.data_dir.path().display().to_string();
    assert!(!listing.contains(&data_dir), "a job record shows {data_dir}: {listing}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batches_take_a_diagnosis_turn_too() {
    let server = TestServer::start(
        Some(&synthetic_model_bytes(47)),
        None,
        &["--max-concurrent-diagnoses", "1", "--diagnosis-wait-s", "0"],
    )
    .await;
    // A record whose body trickles holds the one turn (turns are taken before bodies are read).
    let mut holder = TcpStream::connect(host(&server)).await.unwrap();
    let head = "POST /v1/diagnose?sample_rate_hz=12000&shaft_speed_rpm=1797 HTTP/1.1\r\nHost: x\r\n\
                content-type: application/octet-stream\r\ncontent-length: 48000\r\n\r\n";
    holder.write_all(head.as_bytes()).await.unwrap();
    // The record's own first bytes (zeros there would be a 21 ms dropout in its only window, which is refused).
    let signal = f32_body(&synthetic_signal(FaultLabel::OuterRace, 1.0, 11));
    holder.write_all(&signal[..1000]).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", FS_HZ.to_string())
        .text("shaft_speed_rpm", RPM.to_string())
        .part(
            "file",
            reqwest::multipart::Part::bytes(npy_bytes(&synthetic_signal(FaultLabel::Healthy, 1.0, 10)))
                .file_name("a.npy"),
        );
    let response = client().post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    assert!(response.headers().contains_key("retry-after"));
    let (status, body) = json_of(response).await;
    assert_eq!((status, body["error"]["code"].as_str()), (503, Some("unavailable")), "{body}");
    // Once the record's body is complete it is answered, and the turn is free again.
    holder.write_all(&signal[1000..]).await.unwrap();
    let mut answer = vec![0u8; 256];
    let n = tokio::time::timeout(Duration::from_secs(30), holder.read(&mut answer)).await.unwrap().unwrap();
    assert!(String::from_utf8_lossy(&answer[..n]).starts_with("HTTP/1.1 200"));
    let url = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let response = client().post(url).header("content-type", "application/octet-stream").body(signal).send().await;
    assert_eq!(response.unwrap().status(), 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_whose_reference_signal_would_not_fit_is_refused_at_once() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    // One window of 3600 s at 12 kHz is 43 million samples.
    let huge = support::synthetic_model_bytes_with_window(48, 3600.0);
    let started = Instant::now();
    let response = client().put(server.url("/v1/admin/models/huge")).bearer_auth(TOKEN).body(huge).send().await;
    let (status, body) = json_of(response.unwrap()).await;
    assert_eq!((status, body["error"]["code"].as_str()), (422, Some("invalid_model")), "{body}");
    assert!(body["error"]["message"].as_str().unwrap().contains("window"), "{body}");
    assert!(started.elapsed() < Duration::from_secs(5), "{:?}", started.elapsed());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_records_how_a_running_job_ended() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    let mut spec: Value = serde_json::from_str(SMALL_SPEC).unwrap();
    // Long enough that the job is still running when the server stops, on a fast machine too.
    spec["samples_per_configuration"] = json!(20_000);
    spec["groups"][0]["healthy_samples"] = json!(0);
    spec["groups"][0]["healthy_rms_ratio"] = json!(0.0);
    let response = c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"spec": spec}));
    let response = response.send().await.unwrap();
    assert_eq!(response.status(), 202);
    let url = server.url(response.headers()["location"].to_str().unwrap());
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let (_, job) = json_of(c.get(&url).send().await.unwrap()).await;
        if job["progress"]["done"].as_u64().unwrap_or(0) > 0 {
            break;
        }
        assert!(Instant::now() < deadline, "{job}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (models, data) = server.stop().await;
    let restarted = TestServer::start_in(models, data, Some(TOKEN), &[]).await;
    let (_, list) = json_of(c.get(restarted.url("/v1/jobs")).send().await.unwrap()).await;
    let job = &list["jobs"][0];
    assert_eq!(job["state"], "failed", "{job}");
    let error = job["error"].as_str().unwrap();
    assert!(error.contains("shut down while this job ran") && error.contains("was removed"), "{error}");
    let id = job["id"].as_str().unwrap();
    assert!(!restarted.data_dir.path().join("jobs").join(id).exists(), "partial output left");
    restarted.stop().await;
}

/// `spall serve` as a separate process, for what only a process can show (a signal, a file limit, kill -9).
struct Process {
    child: Child,
    addr: String,
}

impl Process {
    /// Start `spall serve` on a free port with `args`, under `sh -c "ulimit -n FD; exec ..."` when `fd_limit` is set.
    fn start(models: &Path, data: &Path, args: &[&str], fd_limit: Option<u32>) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let addr = format!("127.0.0.1:{port}");
        let mut argv: Vec<String> = vec![
            env!("CARGO_BIN_EXE_spall").into(),
            "serve".into(),
            "--addr".into(),
            addr.clone(),
            "--models-dir".into(),
            models.display().to_string(),
            "--data-dir".into(),
            data.display().to_string(),
        ];
        argv.extend(args.iter().map(|a| a.to_string()));
        let script = match fd_limit {
            Some(n) => format!("ulimit -n {n} && exec \"$@\""),
            None => "exec \"$@\"".to_string(),
        };
        let child = Command::new("sh")
            .arg("-c")
            .arg(script)
            .arg("sh")
            .args(&argv)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let process = Self { child, addr };
        process.wait_ready();
        process
    }

    fn wait_ready(&self) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while std::net::TcpStream::connect(&self.addr).is_err() {
            assert!(Instant::now() < deadline, "spall serve never listened on {}", self.addr);
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn signal(&self, name: &str) {
        let status = Command::new("kill").arg(format!("-{name}")).arg(self.child.id().to_string()).status().unwrap();
        assert!(status.success());
    }

    /// Wait for the process to exit; answers whether it did within `wait`.
    fn exited_within(&mut self, wait: Duration) -> bool {
        let deadline = Instant::now() + wait;
        loop {
            if self.child.try_wait().unwrap().is_some() {
                return true;
            }
            if Instant::now() > deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_with_a_half_sent_request_exits_after_the_grace_period() {
    let (models, data) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut process =
        Process::start(models.path(), data.path(), &["--header-timeout-s", "600", "--shutdown-grace-s", "1"], None);
    let mut partial = TcpStream::connect(&process.addr).await.unwrap();
    partial.write_all(b"POST /v1/diagnose HTTP/1.1\r\nHost: x\r\nContent-Le").await.unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let started = Instant::now();
    process.signal("TERM");
    let exited = tokio::task::spawn_blocking(move || process.exited_within(Duration::from_secs(15))).await.unwrap();
    assert!(exited, "still running {:?} after SIGTERM", started.elapsed());
    let (_, closed) = read_until_closed(&mut partial, Duration::from_secs(5)).await;
    assert!(closed);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_sockets_beyond_the_file_limit_do_not_starve_healthz() {
    let (models, data) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let process = Process::start(models.path(), data.path(), &["--header-timeout-s", "600"], Some(128));
    let mut idle = Vec::new();
    for _ in 0..200 {
        if let Ok(stream) = TcpStream::connect(&process.addr).await {
            idle.push(stream);
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let c = reqwest::Client::builder().timeout(Duration::from_secs(10)).pool_max_idle_per_host(0).build().unwrap();
    let mut answered = 0;
    for _ in 0..10 {
        if let Ok(response) = c.get(format!("http://{}/healthz", process.addr)).send().await {
            answered += usize::from(response.status() == 200);
        }
    }
    assert_eq!(answered, 10, "of 10 /healthz requests");
    drop(idle);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_killed_while_simulating_is_settled_with_its_progress_and_no_partial_output() {
    let (models, data) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut process = Process::start(models.path(), data.path(), &["--admin-token", TOKEN], None);
    let c = client();
    let mut spec: Value = serde_json::from_str(SMALL_SPEC).unwrap();
    // Long enough (tens of seconds) that the job is still simulating when its first progress reaches the disk, on
    // a fast machine too; it is killed as soon as that happens, so its length costs the test nothing.
    spec["samples_per_configuration"] = json!(20_000);
    spec["groups"][0]["healthy_samples"] = json!(0);
    spec["groups"][0]["healthy_rms_ratio"] = json!(0.0);
    let base = format!("http://{}", process.addr);
    let response = c.post(format!("{base}/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"spec": spec}));
    let response = response.send().await.unwrap();
    assert_eq!(response.status(), 202);
    let id = json_of(response).await.1["id"].as_str().unwrap().to_string();
    // Wait until a progress figure is on disk, then kill the process without warning.
    let record = data.path().join("jobs").join(format!("{id}.json"));
    let deadline = Instant::now() + Duration::from_secs(60);
    let saved_done = loop {
        let on_disk: Value = serde_json::from_slice(&std::fs::read(&record).unwrap()).unwrap();
        let done = on_disk["progress"]["done"].as_u64().unwrap_or(0);
        if on_disk["state"] == "running" && done > 0 {
            break done;
        }
        assert!(Instant::now() < deadline, "{on_disk}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    process.signal("KILL");
    assert!(process.exited_within(Duration::from_secs(10)));
    assert!(data.path().join("jobs").join(&id).exists(), "the killed job had written output");
    let restarted = Process::start(models.path(), data.path(), &[], None);
    let (_, job) = json_of(c.get(format!("http://{}/v1/jobs/{id}", restarted.addr)).send().await.unwrap()).await;
    assert_eq!(job["state"], "failed", "{job}");
    assert!(job["progress"]["done"].as_u64().unwrap() >= saved_done, "{job}");
    let error = job["error"].as_str().unwrap();
    assert!(error.contains("interrupted") && error.contains("was removed"), "{error}");
    assert!(!data.path().join("jobs").join(&id).exists(), "partial output left behind");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn racing_creations_and_a_deletion_during_an_upload_get_clear_answers() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    // Eight create-only PUTs of one id at once: exactly one creates it, the others are told it exists.
    let machine = json!({"id": "race", "bearing": "6205-cwru-de", "speeds_rpm": [1797], "sample_rate_hz": 12000});
    let url = server.url("/v1/admin/machines/race?create_only=true");
    let puts: Vec<_> = (0..8).map(|_| tokio::spawn(c.put(&url).bearer_auth(TOKEN).json(&machine).send())).collect();
    let mut statuses = Vec::new();
    for put in puts {
        let (status, body) = json_of(put.await.unwrap().unwrap()).await;
        if status == 409 {
            assert_eq!(body["error"]["code"], "conflict", "{body}");
        }
        statuses.push(status);
    }
    assert_eq!(statuses.iter().filter(|&&s| s == 201).count(), 1, "{statuses:?}");
    assert_eq!(statuses.iter().filter(|&&s| s == 409).count(), 7, "{statuses:?}");

    // An upload whose machine is deleted half-way through its body is a 404 saying so, not a 500.
    let body = npy_bytes(&synthetic_signal(FaultLabel::Healthy, 1.0, 3));
    let mut stream = TcpStream::connect(host(&server)).await.unwrap();
    let head = format!(
        "PUT /v1/admin/machines/race/recordings/first?sample_rate_hz=12000&rpm=1797 HTTP/1.1\r\nHost: {}\r\n\
         Authorization: Bearer {TOKEN}\r\nContent-Type: application/octet-stream\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
        host(&server),
        body.len()
    );
    stream.write_all(head.as_bytes()).await.unwrap();
    let half = body.len() / 2;
    stream.write_all(&body[..half]).await.unwrap();
    stream.flush().await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let deleted = c.delete(server.url("/v1/admin/machines/race")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(deleted.status(), 204);
    stream.write_all(&body[half..]).await.unwrap();
    let (answer, _) = read_until_closed(&mut stream, Duration::from_secs(20)).await;
    let (status, error) = parse_answer(&answer);
    assert_eq!(status, 404, "{answer}");
    assert_eq!(error["error"]["code"], "not_found", "{answer}");
    let message = error["error"]["message"].as_str().unwrap();
    assert!(message.contains("was deleted while its recording 'first' was being uploaded"), "{message}");
    // Nothing of the machine is left to load.
    assert!(!server.data_dir.path().join("machines/race").exists());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_answer_before_the_body_is_read_says_the_connection_closes() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    // An upload without the token: 401 before any of its 100000 bytes is read, and the connection closes.
    let request = format!(
        "PUT /v1/admin/machines/m/recordings/r HTTP/1.1\r\nHost: {}\r\nContent-Type: application/octet-stream\r\n\
         Content-Length: 100000\r\n\r\n0123456789",
        host(&server)
    );
    let (answer, closed) = raw_exchange(&host(&server), request.as_bytes(), Duration::from_secs(10)).await;
    let (status, body) = parse_answer(&answer);
    assert_eq!(status, 401, "{body}");
    assert!(answer.to_ascii_lowercase().contains("connection: close"), "{answer}");
    assert!(closed, "the connection stayed open: {answer}");
    // A request whose body was read keeps its connection: the same connection answers a second request.
    let healthz = format!("GET /healthz HTTP/1.1\r\nHost: {}\r\n\r\n", host(&server));
    let (answer, _) = raw_exchange(&host(&server), healthz.repeat(2).as_bytes(), Duration::from_secs(2)).await;
    assert_eq!(answer.matches("HTTP/1.1 200").count(), 2, "{answer}");
    assert!(!answer.to_ascii_lowercase().contains("connection: close"), "{answer}");
    server.stop().await;
}
