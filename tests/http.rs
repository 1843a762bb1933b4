//! The real server on port 0, used over HTTP: diagnosis (JSON, binary, batches), errors, models and hot swaps,
//! admin auth, background jobs.

mod support;

use std::time::Duration;

use serde_json::{json, Value};
use spall::domain::FaultLabel;
use support::{f32_body, json_of, synthetic_model_bytes, synthetic_signal, wait_for_job, TestServer, FS_HZ, RPM};

const TOKEN: &str = "test-admin-token";

fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(60)).build().unwrap()
}

fn assert_error_body(value: &Value, code: &str) {
    assert_eq!(value["error"]["code"], code, "{value}");
    assert!(value["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{value}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_ready_openapi_metrics_and_request_ids() {
    let server = TestServer::start(None, None, &[]).await;
    let c = client();
    let health = c.get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(health.status(), 200);
    assert!(health.headers().get("x-request-id").is_some());
    // No default model: not ready, with Retry-After.
    let ready = c.get(server.url("/readyz")).send().await.unwrap();
    assert_eq!(ready.status(), 503);
    assert!(ready.headers().get("retry-after").is_some());
    assert_error_body(&json_of(ready).await.1, "unavailable");
    let spec = c.get(server.url("/openapi.yaml")).send().await.unwrap().text().await.unwrap();
    assert!(spec.starts_with("openapi: 3.1"));
    let missing = c.get(server.url("/no/such/route")).send().await.unwrap();
    assert_eq!(missing.status(), 404);
    assert_error_body(&json_of(missing).await.1, "not_found");
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(
        metrics.contains("spall_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 1"),
        "{metrics}"
    );
    assert!(metrics.contains("spall_jobs{state=\"running\"} 0"));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn json_and_binary_diagnoses_give_the_right_labels() {
    let model = synthetic_model_bytes(1);
    let server = TestServer::start(Some(&model), None, &[]).await;
    let c = client();
    assert_eq!(c.get(server.url("/readyz")).send().await.unwrap().status(), 200);
    for (k, label) in [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace].into_iter().enumerate() {
        let samples = synthetic_signal(label, 2.0, 90_000 + k as u64);
        let body = json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": samples});
        let (status, answer) = json_of(c.post(server.url("/v1/diagnose")).json(&body).send().await.unwrap()).await;
        assert_eq!(status, 200, "{answer}");
        assert_eq!(answer["label"], label.as_str(), "{answer}");
        assert_eq!(answer["windows"].as_array().unwrap().len(), 2);
        assert_eq!(answer["model"]["id"], "default");
        let total: f64 = answer["scores"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
        assert!((total - 1.0).abs() < 1e-9, "{answer}");
        let bpfo = answer["characteristic_frequencies"]["orders"]["bpfo"].as_f64().unwrap();
        assert!((bpfo - 3.5848).abs() < 1e-3);
        // The named line evidence: the fault's own first line stands far above its background, the other race's not.
        let line = |name: &str| {
            let found = answer["lines"].as_array().unwrap().iter().find(|l| l["line"] == name).cloned();
            found.unwrap_or_else(|| panic!("no {name} line: {answer}"))["peak_to_background"][0].as_f64().unwrap()
        };
        let (outer, inner) = (line("bpfo"), line("bpfi"));
        match label {
            FaultLabel::OuterRace => assert!(outer > 10.0 && inner < outer / 3.0, "{outer} {inner}: {answer}"),
            FaultLabel::InnerRace => assert!(inner > 10.0 && outer < inner / 3.0, "{outer} {inner}: {answer}"),
            _ => assert!(outer < 5.0 && inner < 5.0, "{outer} {inner}: {answer}"),
        }

        let url =
            server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_hz={}&include=spectrum", RPM / 60.0));
        let response =
            c.post(url).header("content-type", "application/octet-stream").body(f32_body(&samples)).send().await;
        let (status, answer) = json_of(response.unwrap()).await;
        assert_eq!(status, 200, "{answer}");
        assert_eq!(answer["label"], label.as_str(), "binary: {answer}");
        let evidence = &answer["evidence"];
        let points = evidence["orders"].as_array().unwrap().len();
        assert!(points > 100 && points <= 4096, "{points} evidence points");
        assert_eq!(evidence["features"].as_array().unwrap().len(), 30);
    }
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("spall_diagnoses_total{label=\"outer_race\"} 2"), "{metrics}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_the_right_status_and_one_error_body() {
    let model = synthetic_model_bytes(2);
    let server = TestServer::start(Some(&model), None, &["--max-body-bytes", "200000", "--max-samples", "40000"]).await;
    let c = client();
    let diagnose = server.url("/v1/diagnose");
    let one_second = synthetic_signal(FaultLabel::Healthy, 1.0, 5);

    let no_type = c.post(&diagnose).body("{}").send().await.unwrap();
    assert_eq!(no_type.status(), 415);
    assert_error_body(&json_of(no_type).await.1, "unsupported_media_type");

    let broken =
        c.post(&diagnose).header("content-type", "application/json").body("{\"sample_rate_hz\": 12").send().await;
    let (status, body) = json_of(broken.unwrap()).await;
    assert_eq!((status, body["error"]["code"].as_str()), (400, Some("malformed_request")), "{body}");

    let cases = [
        (json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": -5.0, "acceleration": [0.0, 1.0]}), "shaft_speed_rpm"),
        (json!({"sample_rate_hz": 0.0, "shaft_speed_rpm": RPM, "acceleration": [0.0, 1.0]}), "sample_rate_hz"),
        (json!({"sample_rate_hz": FS_HZ, "acceleration": [0.0, 1.0]}), "shaft_speed_rpm"),
        (json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": []}), "acceleration"),
        // 0.05 s: far too short for the bands the model reads.
        (json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": &one_second[..600]}), "acceleration"),
        // 2 kHz sampling cannot reach order 15 of a 30 Hz shaft.
        (
            json!({"sample_rate_hz": 200.0, "shaft_speed_rpm": RPM, "acceleration": &one_second[..2000]}),
            "sample_rate_hz",
        ),
        (
            json!({"sample_rate_hz": FS_HZ, "shaft_speed_rpm": RPM, "acceleration": [1.0, 2.0], "window_s": -1.0}),
            "window_s",
        ),
    ];
    for (body, field) in cases {
        let (status, answer) = json_of(c.post(&diagnose).json(&body).send().await.unwrap()).await;
        assert_eq!(status, 422, "{field}: {answer}");
        assert_eq!(answer["error"]["field"], field, "{answer}");
    }

    let mut nan = f32_body(&one_second[..12_000]);
    nan[400..404].copy_from_slice(&f32::NAN.to_le_bytes());
    let url = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let (status, answer) =
        json_of(c.post(&url).header("content-type", "application/octet-stream").body(nan).send().await.unwrap()).await;
    assert_eq!((status, answer["error"]["field"].as_str()), (422, Some("acceleration")), "{answer}");
    assert!(answer["error"]["message"].as_str().unwrap().contains("sample 100"), "{answer}");

    let odd = c.post(&url).header("content-type", "application/octet-stream").body(vec![0u8; 7]).send().await.unwrap();
    assert_eq!(odd.status(), 400);

    let too_many = f32_body(&synthetic_signal(FaultLabel::Healthy, 4.0, 6)[..45_000]);
    let response = c.post(&url).header("content-type", "application/octet-stream").body(too_many).send().await;
    assert_eq!(response.unwrap().status(), 413);
    let too_big = vec![0u8; 300_000];
    let response = c.post(&url).header("content-type", "application/octet-stream").body(too_big).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!(status, 413, "{answer}");

    let unknown_model = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}&model=nope"));
    let response = c
        .post(unknown_model)
        .header("content-type", "application/octet-stream")
        .body(f32_body(&one_second))
        .send()
        .await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!((status, answer["error"]["code"].as_str()), (404, Some("not_found")), "{answer}");

    let bad_query = server.url("/v1/diagnose?sample_rate_hz=fast");
    let response = c.post(bad_query).header("content-type", "application/octet-stream").body(vec![0u8; 8]).send().await;
    assert_eq!(response.unwrap().status(), 400);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_with_a_corrupt_file_answers_every_file() {
    let model = synthetic_model_bytes(3);
    let server = TestServer::start(Some(&model), None, &[]).await;
    let dir = tempfile::tempdir().unwrap();
    let outer = dir.path().join("outer.npy");
    spall::formats::npy::write_npy(
        &outer,
        &synthetic_signal(FaultLabel::OuterRace, 1.5, 11),
        spall::formats::npy::NpyDtype::F32,
    )
    .unwrap();
    let inner = dir.path().join("inner.wav");
    let rate = spall::domain::SampleRate::new(FS_HZ).unwrap();
    let inner_samples: Vec<f64> = synthetic_signal(FaultLabel::InnerRace, 1.0, 12).iter().map(|v| v / 8.0).collect();
    spall::formats::wav::write_wav_f32(&inner, &inner_samples, rate).unwrap();
    let mut corrupt = std::fs::read(&outer).unwrap();
    corrupt.truncate(40);
    let form = reqwest::multipart::Form::new()
        .text("shaft_speed_rpm", RPM.to_string())
        .text("sample_rate_hz", FS_HZ.to_string())
        .part("file", reqwest::multipart::Part::bytes(std::fs::read(&outer).unwrap()).file_name("outer.npy"))
        .part("file", reqwest::multipart::Part::bytes(corrupt).file_name("broken.npy"))
        .part("file", reqwest::multipart::Part::bytes(std::fs::read(&inner).unwrap()).file_name("inner.wav"))
        .part("file", reqwest::multipart::Part::bytes(b"hello".to_vec()).file_name("notes.txt.bin"));
    let response = client().post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let (status, answer) = json_of(response).await;
    assert_eq!(status, 200, "{answer}");
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    assert_eq!(results[0]["file"], "outer.npy");
    assert_eq!(results[0]["diagnosis"]["label"], "outer_race", "{answer}");
    assert_eq!(results[1]["file"], "broken.npy");
    assert!(results[1]["error"]["message"].as_str().unwrap().contains("broken.npy"), "{answer}");
    assert!(results[1].get("diagnosis").is_none());
    assert_eq!(results[2]["diagnosis"]["label"], "inner_race", "{answer}");
    assert_eq!(results[3]["error"]["code"], "unsupported_media_type", "{answer}");
    // The scratch files are gone once the answer is sent.
    let uploads = server.data_dir.path().join("uploads");
    assert_eq!(std::fs::read_dir(uploads).unwrap().count(), 0);

    let not_multipart = client().post(server.url("/v1/diagnose/files")).json(&json!({})).send().await.unwrap();
    assert_eq!(not_multipart.status(), 415);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn admin_routes_need_the_token() {
    let model = synthetic_model_bytes(4);
    let closed = TestServer::start(Some(&model), None, &[]).await;
    let c = client();
    let response = c.put(closed.url("/v1/admin/models/x")).body(model.clone()).send().await.unwrap();
    let (status, body) = json_of(response).await;
    assert_eq!(status, 403);
    assert!(body["error"]["message"].as_str().unwrap().contains("SPALL_ADMIN_TOKEN"), "{body}");
    closed.stop().await;

    let open = TestServer::start(Some(&model), Some(TOKEN), &[]).await;
    let url = open.url("/v1/admin/models/x");
    assert_eq!(c.put(&url).body(model.clone()).send().await.unwrap().status(), 401);
    let wrong = c.put(&url).bearer_auth("not-the-token").body(model.clone()).send().await.unwrap();
    assert_eq!(wrong.status(), 401);
    let right = c.put(&url).bearer_auth(TOKEN).body(model.clone()).send().await.unwrap();
    assert_eq!(right.status(), 201);
    let jobs = c.delete(open.url("/v1/jobs/job-x")).send().await.unwrap();
    assert_eq!(jobs.status(), 401);
    open.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn models_are_listed_swapped_rejected_and_unloaded() {
    let first = synthetic_model_bytes(5);
    let second = synthetic_model_bytes(6);
    let server = TestServer::start(Some(&first), Some(TOKEN), &[]).await;
    let c = client();
    let (_, list) = json_of(c.get(server.url("/v1/models")).send().await.unwrap()).await;
    assert_eq!(list["default"], "default");
    assert_eq!(list["models"][0]["metadata"]["classes"], json!(["healthy", "outer_race", "inner_race"]));

    let put = c.put(server.url("/v1/admin/models/v2")).bearer_auth(TOKEN).body(second.clone()).send().await.unwrap();
    let (status, summary) = json_of(put).await;
    assert_eq!((status, summary["default"].as_bool()), (201, Some(false)), "{summary}");
    assert!(server.models_dir.path().join("v2.spall").is_file());
    let again = c.put(server.url("/v1/admin/models/v2?default=true")).bearer_auth(TOKEN).body(second.clone()).send();
    let (status, summary) = json_of(again.await.unwrap()).await;
    assert_eq!((status, summary["default"].as_bool()), (200, Some(true)), "{summary}");

    // A corrupted upload is refused and the default keeps serving.
    let mut corrupted = first.clone();
    let middle = corrupted.len() / 2;
    corrupted[middle] ^= 0x40;
    let bad = c.put(server.url("/v1/admin/models/v2?default=true")).bearer_auth(TOKEN).body(corrupted).send().await;
    let (status, answer) = json_of(bad.unwrap()).await;
    assert_eq!((status, answer["error"]["code"].as_str()), (422, Some("invalid_model")), "{answer}");
    let foreign =
        c.put(server.url("/v1/admin/models/v3")).bearer_auth(TOKEN).body(b"not a model".to_vec()).send().await;
    assert_eq!(foreign.unwrap().status(), 422);
    let (_, model) = json_of(c.get(server.url("/v1/models/v2")).send().await.unwrap()).await;
    assert_eq!(model["default"], true);
    let bad_id = c.put(server.url("/v1/admin/models/..secret")).bearer_auth(TOKEN).body(second.clone()).send().await;
    assert_eq!(bad_id.unwrap().status(), 400);

    let delete_default = c.delete(server.url("/v1/admin/models/v2")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(delete_default.status(), 409);
    let delete = c.delete(server.url("/v1/admin/models/default")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(delete.status(), 204);
    assert_eq!(c.get(server.url("/v1/models/default")).send().await.unwrap().status(), 404);
    // Unloading renames the file aside; nothing is deleted.
    let kept: Vec<String> = std::fs::read_dir(server.models_dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(kept.iter().any(|n| n.starts_with("default.spall.unloaded-")), "{kept:?}");

    // The chosen default survives a restart.
    let (models, data) = server.stop().await;
    let restarted = TestServer::start_in(models, data, Some(TOKEN), &[]).await;
    let (_, list) = json_of(c.get(restarted.url("/v1/models")).send().await.unwrap()).await;
    assert_eq!(list["default"], "v2", "{list}");
    restarted.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_hot_swap_under_load_loses_no_request() {
    let first = synthetic_model_bytes(7);
    let second = synthetic_model_bytes(8);
    let server = TestServer::start(Some(&first), Some(TOKEN), &[]).await;
    let c = client();
    let body = f32_body(&synthetic_signal(FaultLabel::OuterRace, 1.0, 21));
    let url = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let mut requests = Vec::new();
    for _ in 0..50 {
        let (c, url, body) = (c.clone(), url.clone(), body.clone());
        requests.push(tokio::spawn(async move {
            let response =
                c.post(url).header("content-type", "application/octet-stream").body(body).send().await.unwrap();
            json_of(response).await
        }));
    }
    let swap = c.put(server.url("/v1/admin/models/default")).bearer_auth(TOKEN).body(second).send().await.unwrap();
    assert_eq!(swap.status(), 200);
    for request in requests {
        let (status, answer) = request.await.unwrap();
        assert_eq!(status, 200, "{answer}");
        assert_eq!(answer["label"], "outer_race");
    }
    let metrics = c.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("spall_model_swaps_total 1"), "{metrics}");
    server.stop().await;
}

/// Poll `url` until `want` holds of its JSON answer.
async fn wait_until(c: &reqwest::Client, url: &str, want: impl Fn(&Value) -> bool) -> Value {
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        let (_, answer) = json_of(c.get(url).send().await.unwrap()).await;
        if want(&answer) {
            return answer;
        }
        assert!(std::time::Instant::now() < deadline, "never: {answer}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

fn model_ids(list: &Value) -> Vec<String> {
    list["models"].as_array().unwrap().iter().map(|m| m["id"].as_str().unwrap().to_string()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_replicas_on_one_models_folder_follow_each_other() {
    let (first, second) = (synthetic_model_bytes(9), synthetic_model_bytes(10));
    let shared = tempfile::tempdir().unwrap();
    std::fs::write(shared.path().join("default.spall"), &first).unwrap();
    let poll = ["--models-poll-s", "0.2"];
    let a = TestServer::start_replica(shared.path(), Some(TOKEN), &poll).await;
    let b = TestServer::start_replica(shared.path(), Some(TOKEN), &poll).await;
    let c = client();

    // An upload to one replica, made the default, reaches the other.
    let put = c.put(a.url("/v1/admin/models/v2?default=true")).bearer_auth(TOKEN).body(second.clone()).send();
    assert_eq!(put.await.unwrap().status(), 201);
    let list = wait_until(&c, &b.url("/v1/models"), |l| l["default"] == "v2").await;
    assert_eq!(model_ids(&list), ["default", "v2"]);
    let samples = synthetic_signal(FaultLabel::OuterRace, 1.0, 31);
    let url = b.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let response = c.post(url).header("content-type", "application/octet-stream").body(f32_body(&samples)).send();
    let (status, answer) = json_of(response.await.unwrap()).await;
    assert_eq!((status, answer["model"]["id"].as_str()), (200, Some("v2")), "{answer}");

    // An unload on one replica drops the model on the other.
    let delete = c.delete(a.url("/v1/admin/models/default")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(delete.status(), 204);
    let list = wait_until(&c, &b.url("/v1/models"), |l| model_ids(l) == ["v2"]).await;
    assert_eq!(list["default"], "v2");

    // A file copied in by other means is not loaded while it is incomplete, and is once it is whole; a temporary
    // file of an upload in progress is never looked at.
    std::fs::write(shared.path().join(".v4.spall.tmp-1-0"), &first[..first.len() / 2]).unwrap();
    std::fs::write(shared.path().join("v3.spall"), &first[..first.len() / 2]).unwrap();
    tokio::time::sleep(Duration::from_millis(800)).await;
    let (_, list) = json_of(c.get(b.url("/v1/models")).send().await.unwrap()).await;
    assert_eq!(model_ids(&list), ["v2"], "a half-written file was loaded");
    std::fs::write(shared.path().join("v3.spall"), &first).unwrap();
    wait_until(&c, &b.url("/v1/models"), |l| model_ids(l) == ["v2", "v3"]).await;
    wait_until(&c, &a.url("/v1/models"), |l| model_ids(l) == ["v2", "v3"]).await;
    let metrics = c.get(b.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(!metrics.contains("spall_model_swaps_total 0"), "{metrics}");
    a.stop().await;
    b.stop().await;
}

const SMALL_JOB_SPEC: &str = r#"{
  "name": "job-set", "seed": 3, "bearing": "6205-cwru-de",
  "contact": {"law": "dry_hertz", "damping_n_s_per_m": 20.0},
  "duration_s": 0.2, "sample_rate_hz": 12000.0, "settling_s": 0.02, "samples_per_configuration": 1,
  "groups": [
    {"name": "a", "faults": ["outer_race", "inner_race"], "speeds_rpm": [1797.0], "static_loads_n": [300.0],
     "spans_deg": [1.8, 2.4], "depth_ratios": [0.9], "snr_db": 10.0},
    {"name": "b", "faults": ["outer_race", "inner_race"], "speeds_rpm": [1750.0], "static_loads_n": [500.0],
     "spans_deg": [6.0], "depth_ratios": [0.3], "snr_db": 5.0}
  ]
}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_training_set_job_runs_reports_progress_and_can_be_cancelled() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    let spec: Value = serde_json::from_str(SMALL_JOB_SPEC).unwrap();
    let start = c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"spec": spec})).send();
    let response = start.await.unwrap();
    assert_eq!(response.status(), 202);
    let location = response.headers()["location"].to_str().unwrap().to_string();
    let (_, job) = json_of(response).await;
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    let finished = wait_for_job(&c, &server.url(&location), Duration::from_secs(120), |j| {
        matches!(j["state"].as_str(), Some("succeeded" | "failed" | "cancelled"))
    })
    .await;
    assert_eq!(finished["state"], "succeeded", "{finished}");
    assert_eq!(finished["progress"]["done"], 6);
    assert_eq!(finished["progress"]["total"], 6);
    // Results name the set relative to the data folder.
    let manifest = server.data_dir.path().join(finished["result"]["manifest"].as_str().unwrap());
    assert_eq!(spall::formats::manifest::Manifest::load(&manifest).unwrap().entries.len(), 6);
    let (_, list) = json_of(c.get(server.url("/v1/jobs")).send().await.unwrap()).await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 1);

    // A long job is cancelled while it runs.
    let mut long: Value = serde_json::from_str(SMALL_JOB_SPEC).unwrap();
    long["samples_per_configuration"] = json!(200);
    long["duration_s"] = json!(1.0);
    let response = c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"spec": long})).send();
    let (_, job) = json_of(response.await.unwrap()).await;
    let url = server.url(&format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    wait_for_job(&c, &url, Duration::from_secs(120), |j| {
        j["state"] == "running" && j["progress"]["done"].as_u64().unwrap_or(0) > 0
    })
    .await;
    let cancel = c.delete(&url).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(cancel.status(), 200);
    let cancelled = wait_for_job(&c, &url, Duration::from_secs(120), |j| j["state"] != "running").await;
    assert_eq!(cancelled["state"], "cancelled", "{cancelled}");
    let again = c.delete(&url).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(again.status(), 409);

    // Bad requests name the field.
    let bad = c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"preset": "nope"})).send();
    let (status, answer) = json_of(bad.await.unwrap()).await;
    assert_eq!((status, answer["error"]["field"].as_str()), (422, Some("preset")), "{answer}");
    let mut negative: Value = serde_json::from_str(SMALL_JOB_SPEC).unwrap();
    negative["groups"][0]["spans_deg"] = json!([0.0]);
    let bad = c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&json!({"spec": negative})).send();
    let (status, answer) = json_of(bad.await.unwrap()).await;
    assert_eq!(status, 422, "{answer}");
    assert!(answer["error"]["field"].as_str().unwrap().contains("spans_deg"), "{answer}");
    assert_eq!(c.get(server.url("/v1/jobs/job-nope")).send().await.unwrap().status(), 404);

    // Job records survive a restart.
    let (models, data) = server.stop().await;
    let restarted = TestServer::start_in(models, data, Some(TOKEN), &[]).await;
    let (_, list) = json_of(c.get(restarted.url("/v1/jobs")).send().await.unwrap()).await;
    let states: Vec<&str> = list["jobs"].as_array().unwrap().iter().map(|j| j["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["succeeded", "cancelled"]);
    restarted.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_training_job_trains_a_candidate_model_that_serves() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    let mut spec: Value = serde_json::from_str(SMALL_JOB_SPEC).unwrap();
    spec["duration_s"] = json!(0.5);
    spec["samples_per_configuration"] = json!(3);
    let request = json!({"spec": spec, "train": true, "calls": 4, "make_default": true});
    let response =
        c.post(server.url("/v1/admin/training-sets")).bearer_auth(TOKEN).json(&request).send().await.unwrap();
    assert_eq!(response.status(), 202);
    let location = response.headers()["location"].to_str().unwrap().to_string();
    let job = wait_for_job(&c, &server.url(&location), Duration::from_secs(120), |j| {
        matches!(j["state"].as_str(), Some("succeeded" | "failed" | "cancelled"))
    })
    .await;
    assert_eq!(job["state"], "succeeded", "{job}");
    let id = job["result"]["candidate_model_id"].as_str().unwrap().to_string();
    assert!(job["result"]["cross_validation"]["mean_error"].as_f64().is_some(), "{job}");
    let (status, model) = json_of(c.get(server.url(&format!("/v1/models/{id}"))).send().await.unwrap()).await;
    assert_eq!((status, model["default"].as_bool()), (200, Some(true)), "{model}");
    assert_eq!(model["metadata"]["classes"], json!(["outer_race", "inner_race"]));
    // The candidate answers diagnoses as the default model.
    let samples = synthetic_signal(FaultLabel::OuterRace, 1.0, 77);
    let url = server.url(&format!("/v1/diagnose?sample_rate_hz={FS_HZ}&shaft_speed_rpm={RPM}"));
    let response = c.post(url).header("content-type", "application/octet-stream").body(f32_body(&samples)).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["model"]["id"], id.as_str());
    server.stop().await;
}

/// The cuts of CWRU records (their first seconds, by `tests/fixtures/make_cuts.py`).
const CWRU_CUTS: &str = "tests/fixtures/cwru";

/// Samples `[start_s, start_s + seconds)` of a channel of a CWRU record's cut.
fn cwru_window(file: &str, channel: &str, rate_hz: f64, start_s: f64, seconds: f64) -> Vec<f64> {
    let path = std::path::Path::new(CWRU_CUTS).join(file);
    let recording = spall::formats::read_recording(&path, &spall::formats::ReadOptions::with_channel(channel)).unwrap();
    let start = (start_s * rate_hz) as usize;
    recording.samples[start..start + (seconds * rate_hz) as usize].to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_model_diagnoses_real_cwru_windows_over_json_binary_and_files() {
    let model = std::fs::read("models/default.spall").unwrap();
    let server = TestServer::start(Some(&model), None, &[]).await;
    let c = client();

    // Outer race, 0.007 in, 0 HP, as JSON.
    let outer = cwru_window("12k_Drive_End_OR007@6_0_130.mat", "X130_DE_time", 12_000.0, 1.0, 1.0);
    let body = json!({"sample_rate_hz": 12_000.0, "shaft_speed_rpm": 1796.0, "acceleration": outer});
    let (status, answer) = json_of(c.post(server.url("/v1/diagnose")).json(&body).send().await.unwrap()).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("outer_race")), "{answer}");

    // Inner race, 0.021 in, 0 HP, as binary f32.
    let inner = cwru_window("12k_Drive_End_IR021_0_209.mat", "X209_DE_time", 12_000.0, 2.0, 1.0);
    let url = server.url("/v1/diagnose?sample_rate_hz=12000&shaft_speed_rpm=1797");
    let response = c.post(&url).header("content-type", "application/octet-stream").body(f32_body(&inner)).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("inner_race")), "{answer}");

    // Healthy: the second half of the baseline (never used in training), sent at its own 48 kHz.
    let healthy = cwru_window("normal_0_97.mat", "X097_DE_time", 48_000.0, 3.0, 1.0);
    let url = server.url("/v1/diagnose?sample_rate_hz=48000&shaft_speed_rpm=1796");
    let response =
        c.post(&url).header("content-type", "application/octet-stream").body(f32_body(&healthy)).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("healthy")), "{answer}");
    assert!(answer["warnings"].as_array().unwrap().iter().any(|w| w["code"] == "decimated"), "{answer}");

    // An outer race window as a 40 kHz acquisition would give it (10/3 of the model's 12 kHz, not a whole multiple):
    // the service resamples it down to the model's rate. (Resampled up here from 12 kHz, so 6-20 kHz is empty.)
    let rate = |hz: f64| spall::domain::SampleRate::new(hz).unwrap();
    let outer_40k = spall::dsp::resample(&outer, rate(12_000.0), rate(40_000.0)).unwrap();
    let url = server.url("/v1/diagnose?sample_rate_hz=40000&shaft_speed_rpm=1796");
    let response =
        c.post(&url).header("content-type", "application/octet-stream").body(f32_body(&outer_40k)).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!((status, answer["label"].as_str()), (200, Some("outer_race")), "{answer}");
    assert!(answer["warnings"].as_array().unwrap().iter().any(|w| w["code"] == "decimated"), "{answer}");
    // The same acquisition clipped at half its peak: the flat tops are seen on the record as sent, before the
    // resampling to the model's rate would round them off.
    let peak = outer_40k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let clipped: Vec<f64> = outer_40k.iter().map(|v| v.clamp(-peak / 2.0, peak / 2.0)).collect();
    let response =
        c.post(&url).header("content-type", "application/octet-stream").body(f32_body(&clipped)).send().await;
    let (status, answer) = json_of(response.unwrap()).await;
    assert_eq!(status, 200, "{answer}");
    let codes: Vec<&str> = answer["warnings"].as_array().unwrap().iter().filter_map(|w| w["code"].as_str()).collect();
    assert!(codes.contains(&"clipping") && codes.contains(&"decimated"), "{answer}");

    // A whole file (a 2 s cut of a real record) through the batch route: the rate comes from the form, the speed
    // from the file.
    let file = std::fs::read(std::path::Path::new(CWRU_CUTS).join("12k_Drive_End_IR014_0_169.mat")).unwrap();
    let form = reqwest::multipart::Form::new()
        .text("sample_rate_hz", "12000")
        .part("file", reqwest::multipart::Part::bytes(file).file_name("12k_Drive_End_IR014_0_169.mat"));
    let response = c.post(server.url("/v1/diagnose/files")).multipart(form).send().await.unwrap();
    let (status, answer) = json_of(response).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["results"][0]["diagnosis"]["label"], "inner_race", "{answer}");
    server.stop().await;
}
