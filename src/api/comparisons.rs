//! `POST /api/v1/comparisons`: one simulation request on both drivelines (MODEL.md §13).

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Query, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

use super::simulations::{compute_wide, json_error, negotiated_headers};
use super::{ApiError, AppState, body, request};
use crate::sim::SimulationRequest;
use crate::sim::compare::{Comparison, Threads, compare, comparison_request};

/// Query of a comparison.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct CompareQuery {
    /// Include both runs' signals (default: summaries, diagnostics and differences only).
    #[serde(default)]
    pub include_signals: bool,
}

/// Run one simulation request on the GN-CVT and on the TC-CVT baseline.
#[utoipa::path(post, path = "/api/v1/comparisons", tag = "simulation", operation_id = "compare",
    params(CompareQuery),
    request_body(content = SimulationRequest, content_type = "application/json",
        description = "A simulation request without `parameters.driveline.kind` (the comparison sets it); without a `scenario` it runs `stall_compare`",
        example = json!({"scenario": "stall_compare"})),
    responses(
        (status = 200, description = "Both summaries (and diagnostics), the difference table, and with `include_signals=true` both signal sets",
            body = Comparison),
        (status = 400, description = "The body is not valid JSON", body = super::error::ErrorBody),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody),
        (status = 413, description = "The body exceeds the size limit", body = super::error::ErrorBody),
        (status = 415, description = "The body is not application/json", body = super::error::ErrorBody),
        (status = 422, description = "A field is invalid or unknown (the message names the driveline whose run refused it), `include_signals` is not a boolean or another query parameter is given, or a run failed numerically",
            body = super::error::ErrorBody),
        (status = 503, description = "Overloaded or timed out", body = super::error::ErrorBody),
    ))]
pub async fn post(
    State(state): State<AppState>,
    query: Result<Query<CompareQuery>, axum::extract::rejection::QueryRejection>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    // The only parameter (the layer refused unknown ones): a value that is not a boolean.
    let Query(q) = query.map_err(|r| {
        ApiError::Validation(crate::error::ValidationError::new(
            "include_signals",
            format!(
                "must be true or false ({})",
                r.body_text()
                    .trim_start_matches("Failed to deserialize query string: ")
            ),
        ))
    })?;
    super::accept::negotiate(&headers, &["application/json"])?;
    let (req, value) = request::simulation_body(&headers, &body?)?;
    let req = comparison_request(&value, req).map_err(ApiError::Validation)?;
    // Both drivelines at once when a second core is free (the time of the longer run
    // instead of the sum), one after the other when not.
    let result: Comparison = compute_wide(&state, 2, move |flag, cores| {
        let threads = if cores >= 2 {
            Threads::Two
        } else {
            Threads::One
        };
        compare(&req, q.include_signals, Some(flag), threads)
    })
    .await??;
    let body = body::stream(move |w| serde_json::to_writer(w, &result).map_err(json_error));
    Ok((negotiated_headers("application/json", None), body).into_response())
}
