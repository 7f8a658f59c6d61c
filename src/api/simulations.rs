//! `POST /api/v1/simulations`: one run to its end, as JSON or (`Accept: text/csv`) CSV.
//!
//! A request that timed out or whose client went away drops the handler future, which raises
//! the run's cancel flag; the run checks it every integration step, so the blocking thread
//! stops at once instead of running to the end.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use axum::body::Bytes;
use axum::extract::State;
use axum::extract::rejection::BytesRejection;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};

use super::{ApiError, AppState, accept, body, request};
use crate::sim::simulate_cancellable;
use crate::sim::{SimulationRequest, SimulationResult};

/// Raises its flag when dropped: held by the request future, so a timed-out or abandoned
/// request cancels its work.
pub(super) struct CancelOnDrop(pub Arc<AtomicBool>);

impl CancelOnDrop {
    pub fn new() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Runs `work` on a blocking thread within the compute limit (one permit per core), with a
/// cancel flag raised if the returned future is dropped (timeout, client gone).
pub(super) async fn compute<T: Send + 'static>(
    state: &AppState,
    work: impl FnOnce(Arc<AtomicBool>) -> T + Send + 'static,
) -> Result<T, ApiError> {
    compute_wide(state, 1, move |flag, _| work(flag)).await
}

/// [`compute`] for work that can use up to `cores` threads: it waits for one core, takes
/// the others only if they are free at that moment (so it never waits behind, or holds up,
/// other requests for them), and tells `work` how many it holds.
pub(super) async fn compute_wide<T: Send + 'static>(
    state: &AppState,
    cores: u32,
    work: impl FnOnce(Arc<AtomicBool>, u32) -> T + Send + 'static,
) -> Result<T, ApiError> {
    let mut held = state
        .compute
        .clone()
        .acquire_owned()
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    if cores > 1
        && let Ok(more) = state.compute.clone().try_acquire_many_owned(cores - 1)
    {
        held.merge(more);
    }
    let n = held.num_permits() as u32;
    let cancel = CancelOnDrop::new();
    let flag = cancel.0.clone();
    let out = tokio::task::spawn_blocking(move || {
        let out = work(flag, n);
        drop(held);
        out
    })
    .await
    .map_err(|e| ApiError::Internal(format!("compute task failed: {e}")))?;
    drop(cancel);
    Ok(out)
}

/// The answer headers of a negotiated route: its type, `Vary: Accept`, and for CSV a
/// download name.
pub(super) fn negotiated_headers(content_type: &'static str, csv_name: Option<&str>) -> HeaderMap {
    let mut h = HeaderMap::new();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(header::VARY, HeaderValue::from_static("accept"));
    if let Some(name) = csv_name
        && let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{name}\""))
    {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h
}

/// Run one simulation to its end.
#[utoipa::path(post, path = "/api/v1/simulations", tag = "simulation", operation_id = "simulate",
    request_body(content = SimulationRequest, content_type = "application/json",
        example = json!({"scenario": "paper_fig8", "parameters": {}, "sample_interval_s": 0.01})),
    responses(
        (status = 200, description = "The result document; with `Accept: text/csv` the signals as CSV",
            content((SimulationResult = "application/json"), (String = "text/csv")),
            headers(("Vary" = String, description = "`Accept`: the answer's type follows it"),
                ("Content-Disposition" = String, description = "CSV answers only: `attachment; filename=\"gncvt-simulation.csv\"`"))),
        (status = 400, description = "The body is not valid JSON", body = super::error::ErrorBody),
        (status = 406, description = "Neither JSON nor CSV is acceptable", body = super::error::ErrorBody),
        (status = 413, description = "The body exceeds the size limit", body = super::error::ErrorBody),
        (status = 415, description = "The body is not application/json", body = super::error::ErrorBody),
        (status = 422, description = "A field is invalid or unknown, a cap is exceeded, or the run failed numerically",
            body = super::error::ErrorBody),
        (status = 503, description = "Overloaded or timed out", body = super::error::ErrorBody),
    ))]
pub async fn post(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let format = accept::negotiate(&headers, &["application/json", "text/csv"])?;
    let (req, _) = request::simulation_body(&headers, &body?)?;
    let result = compute(&state, move |flag| simulate_cancellable(&req, Some(flag))).await??;
    // The run is done and the core free; the answer streams out as the client takes it.
    let (headers, body) = if format == "text/csv" {
        let body = body::stream(move |w| result.signals.write_csv(w).map_err(csv_error));
        (
            negotiated_headers("text/csv; charset=utf-8", Some("gncvt-simulation.csv")),
            body,
        )
    } else {
        let body = body::stream(move |w| serde_json::to_writer(w, &result).map_err(json_error));
        (negotiated_headers("application/json", None), body)
    };
    Ok((headers, body).into_response())
}

/// A CSV writer's error as the I/O error underneath (a gone client stays `BrokenPipe`).
pub(super) fn csv_error(e: csv::Error) -> std::io::Error {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        other => std::io::Error::other(format!("{other:?}")),
    }
}

pub(super) fn json_error(e: serde_json::Error) -> std::io::Error {
    match e.io_error_kind() {
        Some(kind) => std::io::Error::new(kind, e),
        None => std::io::Error::other(e),
    }
}
