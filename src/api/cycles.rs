//! `GET /api/v1/cycles` and `GET /api/v1/cycles/{name}`: the shipped drive cycles.

use axum::Json;
use axum::extract::Path;
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};

use super::simulations::negotiated_headers;
use super::{ApiError, accept};
use crate::cycles::{CycleInfo, Trace, shipped_infos};
use crate::scenario::SpeedTraceSpec;

/// The shipped drive cycles: name, points, duration, distance and top speed.
#[utoipa::path(get, path = "/api/v1/cycles", tag = "simulation", operation_id = "list_cycles",
    responses((status = 200, description = "The shipped speed traces", body = [CycleInfo]),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody)))]
pub async fn list(headers: HeaderMap) -> Result<Json<Vec<CycleInfo>>, ApiError> {
    accept::negotiate(&headers, &["application/json"])?;
    Ok(Json(shipped_infos()))
}

/// One shipped drive cycle as CSV (`time_s,speed_m_s`, 1 Hz).
#[utoipa::path(get, path = "/api/v1/cycles/{name}", tag = "simulation", operation_id = "get_cycle",
    params(("name" = String, Path, description = "A name of `GET /api/v1/cycles`")),
    responses(
        (status = 200, description = "The trace: CSV (`time_s,speed_m_s`, the default), or with `Accept: application/json` the points as a `speed_trace` takes them",
            content((String = "text/csv"), (SpeedTraceSpec = "application/json")),
            headers(("Vary" = String, description = "`Accept`: the answer's type follows it"),
                ("Content-Disposition" = String, description = "CSV answers only: `attachment; filename=\"NAME.csv\"`"))),
        (status = 404, description = "No such cycle", body = super::error::ErrorBody),
        (status = 406, description = "Neither CSV nor JSON is acceptable", body = super::error::ErrorBody),
    ))]
pub async fn get(Path(name): Path<String>, headers: HeaderMap) -> Result<Response, ApiError> {
    let format = accept::negotiate(&headers, &["text/csv", "application/json"])?;
    let trace = Trace::shipped(&name).ok_or_else(|| {
        // A scenario name (`cycle_udds`) is the likeliest slip: say so.
        let hint = name
            .strip_prefix("cycle_")
            .filter(|n| Trace::shipped(n).is_some())
            .map(|n| format!(" (`{name}` is the scenario that runs `{n}`)"))
            .unwrap_or_default();
        ApiError::CycleNotFound(format!(
            "no shipped cycle is named `{name}`{hint}; the cycles are {}",
            crate::cycles::names().collect::<Vec<_>>().join(", ")
        ))
    })?;
    if format == "application/json" {
        let points = SpeedTraceSpec {
            cycle: None,
            time_s: Some(trace.time_s),
            speed_m_s: Some(trace.speed_m_s),
        };
        return Ok((negotiated_headers("application/json", None), Json(points)).into_response());
    }
    let file = format!("{name}.csv");
    Ok((
        negotiated_headers("text/csv; charset=utf-8", Some(&file)),
        trace.to_csv(),
    )
        .into_response())
}
