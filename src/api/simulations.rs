//! `POST /api/v1/simulations`: one run to its end, as JSON or (`Accept: text/csv`) CSV.
//!
//! The run advances in chunks of [`CHUNK_S`] simulated seconds and checks between chunks
//! whether its request is still wanted: a request that timed out or whose client went away
//! drops the handler future, which raises the run's cancel flag, so the blocking thread stops
//! within one chunk instead of running to the end.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::http::{HeaderMap, header};
use axum::response::{IntoResponse, Response};

use super::{ApiError, accept};
use crate::error::SimulationError;
use crate::sim::run::finish;
use crate::sim::{SimulationRequest, SimulationResult};

/// Simulated time between two checks of the cancel flag.
pub const CHUNK_S: f64 = 0.1;

/// Runs `req` to its end in chunks of [`CHUNK_S`], asking `stop` between chunks; `stop`
/// answering `true` ends the run with [`SimulationError::Cancelled`]. The CLI runs the same
/// chunks, so REST and CLI give identical results.
pub fn simulate_chunked(
    req: &SimulationRequest,
    stop: impl Fn() -> bool,
) -> Result<SimulationResult, SimulationError> {
    let started = Instant::now();
    let scenario = req.resolved_scenario()?;
    let mut sim = req.start()?;
    let mut k = 0u64;
    while !sim.is_done() {
        if stop() {
            return Err(SimulationError::Cancelled);
        }
        k += 1;
        sim.advance_to(k as f64 * CHUNK_S)?;
    }
    Ok(finish(&sim, scenario, started))
}

/// Raises its flag when dropped: held by the request future, so a timed-out or abandoned
/// request cancels its run.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Parses a JSON body: 415 when it is not JSON, 400 when it does not parse, 422 naming the
/// field when a value is wrong or unknown.
pub fn parse_json_request(headers: &HeaderMap, body: &[u8]) -> Result<SimulationRequest, ApiError> {
    match accept::content_type(headers) {
        Some(ct) if accept::is_json(&ct) => {}
        other => {
            return Err(ApiError::UnsupportedMediaType(format!(
                "expected Content-Type application/json, got {}",
                other.as_deref().unwrap_or("none")
            )));
        }
    }
    let text = std::str::from_utf8(body)
        .map_err(|_| ApiError::Malformed("the body is not UTF-8".into()))?;
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| ApiError::Malformed(format!("the body is not valid JSON: {e}")))?;
    super::schema_check::check("SimulationRequest", &value, "")?;
    Ok(SimulationRequest::from_json(text)?)
}

/// Runs the request off the async runtime; dropping the returned future cancels the run
/// within one chunk.
pub async fn run(req: SimulationRequest) -> Result<SimulationResult, ApiError> {
    let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
    let flag = cancel.0.clone();
    let result = tokio::task::spawn_blocking(move || {
        simulate_chunked(&req, || flag.load(Ordering::Relaxed))
    })
    .await
    .map_err(|e| ApiError::Internal(format!("simulation task failed: {e}")))?
    .map_err(ApiError::from);
    drop(cancel);
    result
}

/// Run one simulation to its end.
#[utoipa::path(post, path = "/api/v1/simulations", tag = "simulation", operation_id = "simulate",
    request_body(content = SimulationRequest, content_type = "application/json",
        example = json!({"scenario": "paper_fig8", "parameters": {}, "sample_interval_s": 0.01})),
    responses(
        (status = 200, description = "The result document; with `Accept: text/csv` the signals as CSV",
            content((SimulationResult = "application/json"), (String = "text/csv"))),
        (status = 400, description = "The body is not valid JSON", body = super::error::ErrorBody),
        (status = 406, description = "Neither JSON nor CSV is acceptable", body = super::error::ErrorBody),
        (status = 413, description = "The body exceeds the size limit", body = super::error::ErrorBody),
        (status = 415, description = "The body is not application/json", body = super::error::ErrorBody),
        (status = 422, description = "A field is invalid or unknown, a cap is exceeded, or the run failed numerically",
            body = super::error::ErrorBody),
        (status = 503, description = "Overloaded or timed out", body = super::error::ErrorBody),
    ))]
pub async fn post(
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let format = accept::negotiate(&headers, &["application/json", "text/csv"])?;
    let req = parse_json_request(&headers, &body?)?;
    let result = run(req).await?;
    if format == "text/csv" {
        let mut buf = Vec::new();
        result
            .signals
            .write_csv(&mut buf)
            .map_err(|e| ApiError::Internal(e.to_string()))?;
        Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], buf).into_response())
    } else {
        let json = serde_json::to_vec(&result).map_err(|e| ApiError::Internal(e.to_string()))?;
        Ok(([(header::CONTENT_TYPE, "application/json")], json).into_response())
    }
}
