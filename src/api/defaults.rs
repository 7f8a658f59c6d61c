//! `GET /api/v1/defaults`: the same document as `gncvt defaults`.

use std::collections::BTreeMap;

use axum::Json;
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use super::simulations::negotiated_headers;
use super::{ApiError, accept};
use crate::params::Parameters;
use crate::scenario::{self, CustomScenario};
use crate::sim::SimulationRequest;

/// The defaults document: typed here so that the spec describes it; `tests/api_rest.rs`
/// checks it equals `crate::defaults_document()`, which `gncvt defaults` prints.
#[derive(Debug, Serialize, ToSchema)]
pub struct Defaults {
    /// The full default parameter set.
    pub parameters: Parameters,
    /// The named scenarios (`"scenario": "<name>"` in a request), by name.
    pub scenarios: BTreeMap<String, CustomScenario>,
    /// The default output grid spacing of a scripted run.
    pub sample_interval_s: f64,
    /// The default output grid spacing of a run on a speed trace (the drive cycles).
    pub sample_interval_speed_trace_s: f64,
}

/// The full default parameter set, the named scenarios and the default sample interval.
#[utoipa::path(get, path = "/api/v1/defaults", tag = "simulation", operation_id = "defaults",
    responses((status = 200, description = "Defaults document, as `gncvt defaults` prints it", body = Defaults),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody)))]
pub async fn get(headers: HeaderMap) -> Result<Response, ApiError> {
    accept::negotiate(&headers, &["application/json"])?;
    let body = Json(Defaults {
        parameters: Parameters::default(),
        scenarios: scenario::all_names()
            .into_iter()
            .filter_map(|n| scenario::named(&n).map(|s| (n, s)))
            .collect(),
        sample_interval_s: SimulationRequest::SAMPLE_INTERVAL_DEFAULT_S,
        sample_interval_speed_trace_s: SimulationRequest::SAMPLE_INTERVAL_SPEED_TRACE_S,
    });
    Ok((negotiated_headers("application/json", None), body).into_response())
}
