//! `GET /api/v1/defaults`: the same document as `gncvt defaults`.

use axum::Json;
use serde_json::Value;

/// The full default parameter set, the named scenarios and the default sample interval.
#[utoipa::path(get, path = "/api/v1/defaults", tag = "simulation", operation_id = "defaults",
    responses((status = 200, description = "Defaults document, as `gncvt defaults` prints it", body = Object,
        content_type = "application/json")))]
pub async fn get() -> Json<Value> {
    Json(crate::defaults_document())
}
