//! `GET /api/v1/datasets/bench-default`: the embedded default bench data.

use axum::http::header;
use axum::response::IntoResponse;

/// The default bench dataset as bench CSV (as `gncvt bench-data`).
#[utoipa::path(get, path = "/api/v1/datasets/bench-default", tag = "fit", operation_id = "bench_default",
    responses((status = 200, description = "Bench CSV", body = String, content_type = "text/csv")))]
pub async fn bench_default() -> impl IntoResponse {
    let csv = tokio::task::spawn_blocking(|| {
        crate::fit::bench::dataset_csv(crate::fit::bench::DEFAULT_SEED)
    })
    .await
    .unwrap_or_default();
    ([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv)
}
