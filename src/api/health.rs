//! `GET /api/v1/health`.

use axum::Json;
use serde::Serialize;
use utoipa::ToSchema;

#[derive(Serialize, ToSchema)]
#[schema(example = json!({"status": "ok", "version": "0.1.0"}))]
pub struct Health {
    pub status: &'static str,
    pub version: &'static str,
}

/// Liveness: the service answers.
#[utoipa::path(get, path = "/api/v1/health", tag = "service", operation_id = "health",
    responses((status = 200, description = "The service is up", body = Health)))]
pub async fn get() -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
    })
}
