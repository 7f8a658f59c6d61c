//! The one error type of the service: every 4xx/5xx body is
//! `{"error": {"code", "message", "field"?}}` (CONTRACT.md), built in one `IntoResponse`.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use crate::error::{SimulationError, ValidationError};
use crate::fit::FitError;

/// The error body of every failed request.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"error": {"code": "validation_failed", "message": "must be > 0", "field": "parameters.vehicle.mass_kg"}}))]
pub struct ErrorBody {
    pub error: ErrorDetail,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ErrorDetail {
    /// Stable machine-readable code, e.g. `validation_failed`, `malformed_body`.
    pub code: &'static str,
    /// What is wrong, in words an engineer can act on.
    pub message: String,
    /// Path of the offending field from the request root, when one field is at fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// A field holds no usable value (422), including unknown fields and exceeded caps.
    #[error("{0}")]
    Validation(ValidationError),
    /// The body is not well-formed JSON or CSV at all (400).
    #[error("{0}")]
    Malformed(String),
    /// The body's content type is not one the route reads (415).
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// None of the `Accept`ed types can be produced (406).
    #[error("this route produces {0}")]
    NotAcceptable(&'static str),
    /// The body exceeds the configured limit (413).
    #[error("the request body exceeds the size limit (--body-limit-bytes)")]
    PayloadTooLarge,
    /// `GET /api/v1/simulations/live` without a WebSocket handshake (426).
    #[error("this route speaks WebSocket only: {0}")]
    UpgradeRequired(String),
    #[error("no route for this path")]
    NotFound,
    #[error("method not allowed on this path")]
    MethodNotAllowed,
    /// Load shedding: every request slot is taken (503).
    #[error("the server is at its concurrency limit; retry later")]
    Overloaded,
    /// Every live-run slot is taken.
    #[error("at most {max} live runs may run at once; retry later")]
    TooManyLiveRuns { max: usize },
    /// The request ran past the configured timeout (503).
    #[error("the request took longer than {timeout_s} s")]
    Timeout { timeout_s: f64 },
    /// The run failed numerically for these inputs (422).
    #[error("{0}")]
    SimulationFailed(String),
    /// The bench data passed validation but could not be fitted (422).
    #[error("{0}")]
    FitFailed(String),
    /// No shipped drive cycle of this name (404); the message lists the names.
    #[error("{0}")]
    CycleNotFound(String),
    /// No batch job of this id is held (never was, expired, or deleted) (404).
    #[error("no batch {0} is held (it may have expired)")]
    BatchNotFound(String),
    /// The batch's table is asked for before it is done (409).
    #[error("{0}")]
    BatchNotDone(String),
    /// The server holds as many batch jobs or table bytes as it may (429: retry once one
    /// expires or is deleted).
    #[error("{0}")]
    BatchCapacity(String),
    /// Anything else; the detail is logged, never sent (500).
    #[error("internal server error")]
    Internal(String),
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::Validation(_) | ApiError::SimulationFailed(_) | ApiError::FitFailed(_) => {
                StatusCode::UNPROCESSABLE_ENTITY
            }
            ApiError::Malformed(_) => StatusCode::BAD_REQUEST,
            ApiError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::NotAcceptable(_) => StatusCode::NOT_ACCEPTABLE,
            ApiError::PayloadTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::UpgradeRequired(_) => StatusCode::UPGRADE_REQUIRED,
            ApiError::NotFound | ApiError::CycleNotFound(_) | ApiError::BatchNotFound(_) => {
                StatusCode::NOT_FOUND
            }
            ApiError::BatchNotDone(_) => StatusCode::CONFLICT,
            ApiError::BatchCapacity(_) => StatusCode::TOO_MANY_REQUESTS,
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::Overloaded | ApiError::TooManyLiveRuns { .. } | ApiError::Timeout { .. } => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    pub fn code(&self) -> &'static str {
        match self {
            ApiError::Validation(_) => "validation_failed",
            ApiError::Malformed(_) => "malformed_body",
            ApiError::UnsupportedMediaType(_) => "unsupported_media_type",
            ApiError::NotAcceptable(_) => "not_acceptable",
            ApiError::PayloadTooLarge => "payload_too_large",
            ApiError::UpgradeRequired(_) => "upgrade_required",
            ApiError::NotFound => "not_found",
            ApiError::CycleNotFound(_) => "cycle_not_found",
            ApiError::BatchNotFound(_) => "batch_not_found",
            ApiError::BatchNotDone(_) => "batch_not_done",
            ApiError::BatchCapacity(_) => "batch_capacity",
            ApiError::MethodNotAllowed => "method_not_allowed",
            ApiError::Overloaded => "overloaded",
            ApiError::TooManyLiveRuns { .. } => "too_many_live_runs",
            ApiError::Timeout { .. } => "timeout",
            ApiError::SimulationFailed(_) => "simulation_failed",
            ApiError::FitFailed(_) => "fit_failed",
            ApiError::Internal(_) => "internal",
        }
    }

    pub fn body(&self) -> ErrorBody {
        let field = match self {
            ApiError::Validation(v) => Some(v.field.clone()),
            _ => None,
        };
        let message = match self {
            ApiError::Validation(v) => v.message.clone(),
            other => other.to_string(),
        };
        ErrorBody {
            error: ErrorDetail {
                code: self.code(),
                message,
                field,
            },
        }
    }
}

impl From<ValidationError> for ApiError {
    fn from(e: ValidationError) -> Self {
        ApiError::Validation(e)
    }
}

impl From<SimulationError> for ApiError {
    fn from(e: SimulationError) -> Self {
        match e {
            SimulationError::Invalid(v) => ApiError::Validation(v),
            SimulationError::Numerical { .. } => ApiError::SimulationFailed(e.to_string()),
            SimulationError::Cancelled => ApiError::Internal(e.to_string()),
        }
    }
}

impl From<FitError> for ApiError {
    fn from(e: FitError) -> Self {
        match e {
            FitError::Invalid(v) => ApiError::Validation(v),
            // Only a request nobody waits for any more is cancelled.
            FitError::Cancelled => ApiError::Internal(e.to_string()),
            other => ApiError::FitFailed(other.to_string()),
        }
    }
}

impl From<axum::extract::rejection::BytesRejection> for ApiError {
    fn from(r: axum::extract::rejection::BytesRejection) -> Self {
        if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::PayloadTooLarge
        } else {
            ApiError::Malformed(r.body_text())
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(detail) = &self {
            tracing::error!(%detail, "internal error");
        }
        let upgrade = matches!(self, ApiError::UpgradeRequired(_));
        let mut resp = (self.status(), Json(self.body())).into_response();
        if upgrade {
            let h = resp.headers_mut();
            h.insert(
                axum::http::header::UPGRADE,
                axum::http::HeaderValue::from_static("websocket"),
            );
            h.insert(
                axum::http::header::CONNECTION,
                axum::http::HeaderValue::from_static("Upgrade"),
            );
        }
        resp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One error of every variant.
    fn every_error() -> Vec<ApiError> {
        let s = String::new;
        vec![
            ApiError::Validation(ValidationError::new("f", "m")),
            ApiError::Malformed(s()),
            ApiError::UnsupportedMediaType(s()),
            ApiError::NotAcceptable("text/csv"),
            ApiError::PayloadTooLarge,
            ApiError::UpgradeRequired(s()),
            ApiError::NotFound,
            ApiError::MethodNotAllowed,
            ApiError::Overloaded,
            ApiError::TooManyLiveRuns { max: 1 },
            ApiError::Timeout { timeout_s: 1.0 },
            ApiError::SimulationFailed(s()),
            ApiError::FitFailed(s()),
            ApiError::CycleNotFound(s()),
            ApiError::BatchNotFound(s()),
            ApiError::BatchNotDone(s()),
            ApiError::BatchCapacity(s()),
            ApiError::Internal(s()),
        ]
    }

    /// The codes the spec gives as examples are codes the server sends: the description
    /// named `malformed_json`, which no answer ever carried (a malformed body is
    /// `malformed_body`).
    #[test]
    fn the_specs_example_codes_are_sent() {
        let spec: serde_json::Value =
            serde_json::from_str(include_str!("../../openapi/openapi.json")).unwrap();
        let schemas = &spec["components"]["schemas"];
        let codes: Vec<&str> = every_error().iter().map(ApiError::code).collect();
        let description = schemas["ErrorDetail"]["properties"]["code"]["description"]
            .as_str()
            .unwrap();
        let mut examples: Vec<&str> = description.split('`').skip(1).step_by(2).collect();
        assert!(!examples.is_empty(), "{description}");
        examples.extend(schemas["ErrorBody"]["example"]["error"]["code"].as_str());
        for code in examples {
            assert!(
                codes.contains(&code),
                "`{code}` is not a code the server sends"
            );
        }
    }
}
