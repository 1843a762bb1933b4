//! `PUT`/`DELETE /v1/admin/machines/{id}`, `GET /v1/machines`, `GET /v1/machines/{id}`,
//! `PUT /v1/admin/machines/{id}/default-model` (promote) and `POST /v1/admin/machines/{id}/commission`.
//!
//! A `PUT` creates (201) or replaces (200) a description; with `?create_only=true` an existing machine is a 409. A
//! `DELETE` removes the machine and its recordings; models commissioned for it stay in the model store (their
//! metadata names the machine) until they are deleted themselves.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::error::ApiError;
use super::extract::{media_type, ApiBytes, ApiPath, ApiQuery, MediaType};
use super::jobs_api::submit;
use super::state::AppState;
use crate::jobs::commission::{CommissionBody, CommissionRequest, COMMISSION_JOB};
use crate::machine::{MachineId, MachineParams};
use crate::machine_store::MachineView;

#[derive(Debug, Serialize)]
pub struct MachineList {
    pub machines: Vec<MachineView>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PutMachineQuery {
    /// Refuse (409) to replace an existing machine.
    #[serde(default)]
    pub create_only: Option<bool>,
}

/// A JSON body of type `T`: 400 when it is not JSON, 422 naming the field when it does not fit.
pub fn json_body<T: serde::de::DeserializeOwned>(headers: &HeaderMap, body: &[u8]) -> Result<T, ApiError> {
    media_type(headers, &[MediaType::Json], None)?;
    serde_json::from_slice(body).map_err(|e| match e.classify() {
        serde_json::error::Category::Data => {
            ApiError::invalid("body", format!("the JSON body does not fit the request schema: {e}"))
        }
        _ => ApiError::malformed(format!("the body is not valid JSON: {e}")),
    })
}

pub fn machine_id(id: &str) -> Result<MachineId, ApiError> {
    Ok(MachineId::new(id)?)
}

pub async fn put_machine(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<PutMachineQuery>,
    headers: HeaderMap,
    ApiBytes(body): ApiBytes,
) -> Result<Response, ApiError> {
    let id = machine_id(&id)?;
    let params: MachineParams = json_body(&headers, &body)?;
    let machines = Arc::clone(&state.machines);
    let create_only = query.create_only.unwrap_or(false);
    let (view, created) = state.run_blocking(move || machines.put(&id, params, create_only)).await??;
    let status = if created { StatusCode::CREATED } else { StatusCode::OK };
    Ok((status, Json(view)).into_response())
}

pub async fn list_machines(State(state): State<AppState>) -> Json<MachineList> {
    Json(MachineList { machines: state.machines.list() })
}

pub async fn get_machine(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<MachineView>, ApiError> {
    Ok(Json(state.machines.get(&machine_id(&id)?)?))
}

pub async fn delete_machine(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<StatusCode, ApiError> {
    let id = machine_id(&id)?;
    let machines = Arc::clone(&state.machines);
    state.run_blocking(move || machines.delete(&id)).await??;
    Ok(StatusCode::NO_CONTENT)
}

/// The body of `PUT /v1/admin/machines/{id}/default-model`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PromoteBody {
    /// A loaded model's id (a commission's candidate, or any other).
    pub model: String,
}

/// Make a model the machine's default: what `POST /v1/diagnose?machine={id}` uses from then on.
pub async fn promote_model(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
    ApiBytes(body): ApiBytes,
) -> Result<Json<MachineView>, ApiError> {
    let id = machine_id(&id)?;
    let PromoteBody { model } = json_body(&headers, &body)?;
    state.machines.get(&id)?;
    crate::model_store::check_id(&model).map_err(|e| ApiError::from(e).with_field("model"))?;
    state.models.get(Some(&model))?;
    let machines = Arc::clone(&state.machines);
    Ok(Json(state.run_blocking(move || machines.promote(&id, &model)).await??))
}

/// Start a commission job for the machine: 202 with the job; its result is the report and the candidate's id.
pub async fn start_commission(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
    ApiBytes(body): ApiBytes,
) -> Result<Response, ApiError> {
    let id = machine_id(&id)?;
    // An empty body is a commission with every default.
    let body: CommissionBody = if body.is_empty() { CommissionBody::default() } else { json_body(&headers, &body)? };
    let request = CommissionRequest::new(id, body);
    let value = serde_json::to_value(&request).map_err(ApiError::internal)?;
    let machines = Arc::clone(&state.machines);
    // Checked here (the machine, its recordings, the derived set), so a bad request is refused at once.
    state.run_cpu(move || request.check(&machines).map(|_| ())).await??;
    submit(&state, COMMISSION_JOB, value).await
}
