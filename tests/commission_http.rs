//! Commissioning a machine through the service, black-box on port 0: describe the CWRU drive end, upload the first
//! half of its healthy record, commission, download and promote the candidate, diagnose real fault cuts with
//! `?machine=`; and every bad input of those routes, each a clear 4xx naming its field.

mod support;

use std::time::Duration;

use serde_json::{json, Value};
use support::{job_finished, json_of, wait_for_job, TestServer};

const TOKEN: &str = "commission-test-token";
const HEALTHY: &str = "tests/fixtures/cwru/normal_0_97.mat";
const INNER_RACE: &str = "tests/fixtures/cwru/12k_Drive_End_IR007_0_105.mat";
const OUTER_RACE: &str = "tests/fixtures/cwru/12k_Drive_End_OR007@6_0_130.mat";

fn client() -> reqwest::Client {
    reqwest::Client::builder().timeout(Duration::from_secs(120)).build().unwrap()
}

/// The CWRU drive end: its bearing, the rig's four motor loads, the 12 kHz of its fault records.
fn drive_end(id: &str) -> Value {
    json!({
        "id": id,
        "bearing": "6205-cwru-de",
        "speeds_rpm": [1797, 1772, 1750, 1730],
        "sample_rate_hz": 12000,
    })
}

async fn put_machine(c: &reqwest::Client, server: &TestServer, id: &str, body: &Value, query: &str) -> (u16, Value) {
    let url = server.url(&format!("/v1/admin/machines/{id}{query}"));
    json_of(c.put(url).bearer_auth(TOKEN).json(body).send().await.unwrap()).await
}

async fn upload(c: &reqwest::Client, server: &TestServer, path: &str, bytes: Vec<u8>) -> (u16, Value) {
    json_of(c.put(server.url(path)).bearer_auth(TOKEN).body(bytes).send().await.unwrap()).await
}

/// The healthy record's first half, as the CWRU file is (48 kHz, which the file does not state).
const FIRST_HALF: &str = "?sample_rate_hz=48000&channel=X097_DE_time&start_s=0&end_s=2";

fn assert_refused(status: u16, body: &Value, expected_status: u16, field: &str) {
    assert_eq!(status, expected_status, "{body}");
    assert_eq!(body["error"]["field"], field, "{body}");
    assert!(body["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{body}");
}

async fn diagnose_file(c: &reqwest::Client, server: &TestServer, path: &str, machine: &str) -> Value {
    let form = reqwest::multipart::Form::new()
        .part("file", reqwest::multipart::Part::bytes(std::fs::read(path).unwrap()).file_name("record.mat"))
        .text("sample_rate_hz", "12000");
    let url = server.url(&format!("/v1/diagnose/files?machine={machine}"));
    let (status, body) = json_of(c.post(url).multipart(form).send().await.unwrap()).await;
    assert_eq!(status, 200, "{body}");
    body["results"][0].clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_machine_is_commissioned_promoted_and_diagnoses_real_faults() {
    // A service default of another bearing, which the candidate must not replace and the machine must not use.
    let server = TestServer::start(Some(&support::synthetic_model_bytes(5)), Some(TOKEN), &[]).await;
    let c = client();
    let (status, created) = put_machine(&c, &server, "cwru-de", &drive_end("cwru-de"), "?create_only=true").await;
    assert_eq!(status, 201, "{created}");
    let recording = "/v1/admin/machines/cwru-de/recordings/first-half";
    let (status, info) =
        upload(&c, &server, &format!("{recording}{FIRST_HALF}"), std::fs::read(HEALTHY).unwrap()).await;
    assert_eq!(status, 201, "{info}");
    assert_eq!((info["rpm"].as_f64(), info["duration_s"].as_f64()), (Some(1796.0), Some(2.0)), "{info}");
    let (_, listed) = json_of(c.get(server.url("/v1/machines/cwru-de/recordings")).send().await.unwrap()).await;
    assert_eq!(listed["recordings"][0]["sha256"].as_str().map(str::len), Some(64), "{listed}");

    let url = server.url("/v1/admin/machines/cwru-de/commission");
    let response = c.post(url).bearer_auth(TOKEN).json(&json!({"calls": 20, "members": 2})).send().await.unwrap();
    assert_eq!(response.status(), 202);
    let location = response.headers()["location"].to_str().unwrap().to_string();
    let job = wait_for_job(&c, &server.url(&location), Duration::from_secs(600), job_finished).await;
    assert_eq!(job["state"], "succeeded", "{job}");
    let candidate = job["result"]["candidate_model_id"].as_str().unwrap().to_string();
    assert!(job["result"]["report"]["cross_validation"].is_object(), "{job}");
    assert!(job["result"]["report"]["total_s"].as_f64().unwrap() > 0.0, "{job}");
    assert!(job["result"]["report"]["line_to_background"].is_array(), "{job}");
    assert_eq!(job["result"]["report"]["chosen"]["members"], 2, "{job}");

    // The candidate names its machine, is not the default, and downloads as a model file both ways.
    let (_, model) = json_of(c.get(server.url(&format!("/v1/models/{candidate}"))).send().await.unwrap()).await;
    assert_eq!(model["default"], false, "{model}");
    assert!(model["metadata"]["rig"].as_str().unwrap().contains("machine cwru-de"), "{model}");
    let file = c.get(server.url(&format!("/v1/models/{candidate}/file"))).send().await.unwrap();
    assert_eq!(file.headers()["content-type"], "application/octet-stream");
    let bytes = file.bytes().await.unwrap();
    let loaded = spall::model_file::from_bytes(&bytes).unwrap();
    assert_eq!(loaded.other_members.len(), 1, "two members, one per draw of the simulated set");
    assert_eq!(loaded.metadata.bearing, spall::bearing::BearingGeometry::preset("6205-cwru-de").unwrap());
    let negotiated = c
        .get(server.url(&format!("/v1/models/{candidate}")))
        .header("accept", "application/octet-stream")
        .send()
        .await
        .unwrap();
    assert_eq!(negotiated.bytes().await.unwrap(), bytes);

    let promote = c.put(server.url("/v1/admin/machines/cwru-de/default-model")).bearer_auth(TOKEN);
    let (status, machine) = json_of(promote.json(&json!({"model": candidate})).send().await.unwrap()).await;
    assert_eq!((status, machine["default_model"].as_str()), (200, Some(candidate.as_str())), "{machine}");

    for (path, label) in [(INNER_RACE, "inner_race"), (OUTER_RACE, "outer_race")] {
        let result = diagnose_file(&c, &server, path, "cwru-de").await;
        assert_eq!(result["diagnosis"]["label"], label, "{path}: {result}");
        assert_eq!(result["diagnosis"]["model"]["id"], candidate.as_str(), "{result}");
        assert_eq!(result["diagnosis"]["machine"], "cwru-de", "{result}");
        assert!(result["diagnosis"].get("machine_warnings").is_none(), "{result}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_machines_and_recordings_are_refused_naming_the_field() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    let mut unknown_bearing = drive_end("m1");
    unknown_bearing["bearing"] = json!("9,7.94");
    let (status, body) = put_machine(&c, &server, "m1", &unknown_bearing, "").await;
    assert_refused(status, &body, 422, "bearing");
    let mut no_speeds = drive_end("m1");
    no_speeds.as_object_mut().unwrap().remove("speeds_rpm");
    let (status, body) = put_machine(&c, &server, "m1", &no_speeds, "").await;
    assert_refused(status, &body, 422, "speeds_rpm");
    let (status, body) = put_machine(&c, &server, "m1", &drive_end("m2"), "").await;
    assert_refused(status, &body, 422, "id");
    assert_eq!(put_machine(&c, &server, "m1", &drive_end("m1"), "").await.0, 201);
    assert_eq!(put_machine(&c, &server, "m1", &drive_end("m1"), "").await.0, 200);
    let (status, body) = put_machine(&c, &server, "m1", &drive_end("m1"), "?create_only=true").await;
    assert_refused(status, &body, 409, "id");

    let healthy = std::fs::read(HEALTHY).unwrap();
    // 48 kHz stated as 8 kHz: below the machine's 12 kHz.
    let wrong_rate = "/v1/admin/machines/m1/recordings/slow?sample_rate_hz=8000&channel=X097_DE_time";
    let (status, body) = upload(&c, &server, wrong_rate, healthy.clone()).await;
    assert_refused(status, &body, 422, "sample_rate_hz");
    let silent = "/v1/admin/machines/m1/recordings/silent?sample_rate_hz=12000&rpm=1797";
    let zeros: String = "0.0\n".repeat(36_000);
    let put = c.put(server.url(silent)).bearer_auth(TOKEN).header("content-type", "text/csv");
    let (status, body) = json_of(put.body(zeros).send().await.unwrap()).await;
    assert_refused(status, &body, 422, "file");
    assert!(body["error"]["message"].as_str().unwrap().contains("silent"), "{body}");
    let too_short = "/v1/admin/machines/m1/recordings/short?sample_rate_hz=48000&channel=X097_DE_time&end_s=0.5";
    let (status, body) = upload(&c, &server, too_short, healthy.clone()).await;
    assert_refused(status, &body, 422, "file");
    let off_speed = "/v1/admin/machines/m1/recordings/fast?sample_rate_hz=48000&channel=X097_DE_time&rpm=3000";
    let (status, body) = upload(&c, &server, off_speed, healthy.clone()).await;
    assert_eq!(status, 422, "{body}");
    for name in ["..%2F..%2Fetc", "a.mat", "%2Fetc%2Fpasswd", "Upper"] {
        let (status, body) = upload(&c, &server, &format!("/v1/admin/machines/m1/recordings/{name}"), vec![1]).await;
        assert_refused(status, &body, 422, "name");
    }
    // Nothing refused was kept.
    let (_, listed) = json_of(c.get(server.url("/v1/machines/m1/recordings")).send().await.unwrap()).await;
    assert_eq!(listed["recordings"], json!([]), "{listed}");
    let scratch = std::fs::read_dir(server.data_dir.path().join("machines/m1/recordings")).unwrap().count();
    assert_eq!(scratch, 0);

    // Settings out of range are refused by name before anything is looked up.
    for (body, field) in
        [(json!({"members": 0}), "members"), (json!({"members": 17}), "members"), (json!({"calls": 0}), "calls")]
    {
        let url = server.url("/v1/admin/machines/m1/commission");
        let (status, answer) = json_of(c.post(url).bearer_auth(TOKEN).json(&body).send().await.unwrap()).await;
        assert_refused(status, &answer, 422, field);
    }
    // A commission needs a recording; a spec names machine recordings, never server paths.
    let (status, body) = json_of(
        c.post(server.url("/v1/admin/machines/m1/commission"))
            .bearer_auth(TOKEN)
            .json(&json!({}))
            .send()
            .await
            .unwrap(),
    )
    .await;
    assert_refused(status, &body, 409, "recordings");
    let mut spec: Value = serde_json::to_value(spall::dataset::DatasetSpec::preset("cwru-de").unwrap()).unwrap();
    let mut messages = Vec::new();
    for file in ["/etc/passwd", "/nonexistent", "normal_0_97.mat", "m1/../../x"] {
        spec["healthy"][0]["file"] = json!(file);
        let url = server.url("/v1/admin/training-sets");
        let (status, body) =
            json_of(c.post(url).bearer_auth(TOKEN).json(&json!({"spec": spec})).send().await.unwrap()).await;
        assert_refused(status, &body, 422, "spec.healthy[0].file");
        messages.push(body["error"]["message"].as_str().unwrap().to_string());
    }
    assert!(messages.windows(2).all(|w| w[0] == w[1]), "the message depends on the path: {messages:?}");
    spec["healthy"][0]["file"] = json!("m1/missing");
    let url = server.url("/v1/admin/training-sets");
    let (status, body) =
        json_of(c.post(url).bearer_auth(TOKEN).json(&json!({"spec": spec})).send().await.unwrap()).await;
    assert_refused(status, &body, 422, "spec.healthy[0].file");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quotas_answer_413_with_what_is_left_and_hold_under_concurrent_uploads() {
    let healthy = std::fs::read(HEALTHY).unwrap();
    let quota = healthy.len() as u64 * 3 / 2;
    let server = TestServer::start(None, Some(TOKEN), &["--machine-quota-bytes", &quota.to_string()]).await;
    let c = client();
    assert_eq!(put_machine(&c, &server, "m1", &drive_end("m1"), "").await.0, 201);
    let path = |name: &str| format!("/v1/admin/machines/m1/recordings/{name}{FIRST_HALF}");
    let (path_a, path_b) = (path("a"), path("b"));
    let (first, second) =
        tokio::join!(upload(&c, &server, &path_a, healthy.clone()), upload(&c, &server, &path_b, healthy.clone()));
    let stored = [&first, &second].iter().filter(|(status, _)| *status == 201).count();
    assert!(stored <= 1, "both uploads fit a quota of {quota}: {first:?} {second:?}");
    for (status, body) in [&first, &second].into_iter().filter(|(status, _)| *status != 201) {
        assert_refused(*status, body, 413, "file");
    }
    if stored == 0 {
        assert_eq!(upload(&c, &server, &path("a"), healthy.clone()).await.0, 201);
    }
    let left = quota - healthy.len() as u64;
    let (status, body) = upload(&c, &server, &path("c"), healthy.clone()).await;
    assert_refused(status, &body, 413, "file");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains(&format!("{left} bytes are left for this upload")), "{message}");
    assert!(message.contains("SPALL_MACHINE_QUOTA_BYTES"), "{message}");
    let (_, listed) = json_of(c.get(server.url("/v1/machines/m1/recordings")).send().await.unwrap()).await;
    assert_eq!(listed["recordings"].as_array().unwrap().len(), 1, "{listed}");
    server.stop().await;

    let server = TestServer::start(None, Some(TOKEN), &["--recordings-quota-bytes", "1000"]).await;
    assert_eq!(put_machine(&c, &server, "m1", &drive_end("m1"), "").await.0, 201);
    let (status, body) = upload(&c, &server, &path("a"), healthy).await;
    assert_refused(status, &body, 413, "file");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("1000 bytes are left for this upload") && message.contains("SPALL_RECORDINGS_QUOTA_BYTES"),
        "{message}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn machines_reload_at_start_and_delete_with_their_recordings() {
    let server = TestServer::start(None, Some(TOKEN), &[]).await;
    let c = client();
    assert_eq!(put_machine(&c, &server, "m1", &drive_end("m1"), "").await.0, 201);
    let path = format!("/v1/admin/machines/m1/recordings/a{FIRST_HALF}");
    assert_eq!(upload(&c, &server, &path, std::fs::read(HEALTHY).unwrap()).await.0, 201);
    let (models, data) = server.stop().await;
    let server = TestServer::start_in(models, data, Some(TOKEN), &[]).await;
    let (status, machine) = json_of(c.get(server.url("/v1/machines/m1")).send().await.unwrap()).await;
    assert_eq!((status, machine["recordings"].as_u64()), (200, Some(1)), "{machine}");
    let (_, list) = json_of(c.get(server.url("/v1/machines")).send().await.unwrap()).await;
    assert_eq!(list["machines"].as_array().unwrap().len(), 1, "{list}");
    let delete = c.delete(server.url("/v1/admin/machines/m1/recordings/a")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(delete.status(), 204);
    let delete = c.delete(server.url("/v1/admin/machines/m1")).bearer_auth(TOKEN).send().await.unwrap();
    assert_eq!(delete.status(), 204);
    let (status, _) = json_of(c.get(server.url("/v1/machines/m1")).send().await.unwrap()).await;
    assert_eq!(status, 404);
    assert!(!server.data_dir.path().join("machines/m1").exists());
    server.stop().await;
}
