//! `GET /api/v1/cycles` and `GET /api/v1/cycles/{name}`: the shipped drive cycles.

use axum::Json;
use axum::extract::Path;
use axum::http::header;
use axum::response::{IntoResponse, Response};

use super::ApiError;
use crate::cycles::{CycleInfo, Trace, shipped_infos};

/// The shipped drive cycles: name, points, duration, distance and top speed.
#[utoipa::path(get, path = "/api/v1/cycles", tag = "simulation", operation_id = "list_cycles",
    responses((status = 200, description = "The shipped speed traces", body = [CycleInfo])))]
pub async fn list() -> Json<Vec<CycleInfo>> {
    Json(shipped_infos())
}

/// One shipped drive cycle as CSV (`time_s,speed_m_s`, 1 Hz).
#[utoipa::path(get, path = "/api/v1/cycles/{name}", tag = "simulation", operation_id = "get_cycle",
    params(("name" = String, Path, description = "A name of `GET /api/v1/cycles`")),
    responses(
        (status = 200, description = "The trace as CSV", body = String, content_type = "text/csv"),
        (status = 404, description = "No such cycle", body = super::error::ErrorBody),
    ))]
pub async fn get(Path(name): Path<String>) -> Result<Response, ApiError> {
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
    Ok((
        [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
        trace.to_csv(),
    )
        .into_response())
}
