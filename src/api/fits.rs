//! `POST /api/v1/fits`: bench CSV (`text/csv`, `?model=`) or JSON `{"measurements", "model"}`.

use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Query, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::IntoParams;

use super::simulations::{compute, json_error, negotiated_headers};
use super::{ApiError, AppState, accept, body, request};
use crate::error::ValidationError;
use crate::fit::{FitDocument, FitRequest, ModelChoice, fit_csv_cancellable, fit_rows_cancellable};

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct FitQuery {
    /// Traction family for a CSV body: auto, tanh, exp or magic. A JSON body may carry its
    /// own `model` instead; both at once must agree (else 422 naming `model`).
    #[param(value_type = Option<ModelChoice>)]
    pub model: Option<String>,
}

enum Input {
    Csv(String, ModelChoice),
    Rows(FitRequest),
}

fn parse(headers: &HeaderMap, query: &FitQuery, body: &[u8]) -> Result<Input, ApiError> {
    let text = request::utf8(body)?;
    let ct = accept::content_type(headers).unwrap_or_default();
    // Checked whatever the body, so a bad `?model=` never passes silently.
    let from_query = query
        .model
        .as_deref()
        .map(str::parse::<ModelChoice>)
        .transpose()?;
    if ct == "text/csv" || ct == "text/plain" {
        return Ok(Input::Csv(text.to_string(), from_query.unwrap_or_default()));
    }
    if !accept::is_json(&ct) {
        return Err(ApiError::UnsupportedMediaType(format!(
            "expected Content-Type text/csv, text/plain or application/json, got {}",
            if ct.is_empty() { "none" } else { &ct }
        )));
    }
    let value = request::json_value(text, "the body")?;
    let mut req: FitRequest = request::from_value(&value, "FitRequest", "")?;
    let in_body = value.get("model").is_some_and(|m| !m.is_null());
    match from_query {
        Some(q) if in_body && q != req.model => {
            return Err(ValidationError::new(
                "model",
                format!(
                    "is {} in the body but {} in `?model=`: give one, or the same in both",
                    req.model.name(),
                    q.name()
                ),
            )
            .into());
        }
        Some(q) => req.model = q,
        None => {}
    }
    Ok(Input::Rows(req))
}

/// Fit traction and loss curves to bench data.
#[utoipa::path(post, path = "/api/v1/fits", tag = "fit", operation_id = "fit", params(FitQuery),
    request_body(description = "Bench CSV (CONTRACT.md; as text/csv or text/plain) or the JSON form",
        content((String = "text/csv"), (String = "text/plain"), (FitRequest = "application/json"))),
    responses(
        (status = 200, description = "The fit document", body = FitDocument),
        (status = 400, description = "The body is not valid JSON or UTF-8", body = super::error::ErrorBody),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody),
        (status = 413, description = "The body exceeds the size limit", body = super::error::ErrorBody),
        (status = 415, description = "Neither text/csv, text/plain nor application/json", body = super::error::ErrorBody),
        (status = 422, description = "A column, row or field is invalid (`validation_failed`; message and field name it; `model` when `?model=` and the body's `model` differ), or data that passed could not be fitted (`fit_failed`)", body = super::error::ErrorBody),
        (status = 503, description = "Overloaded or timed out", body = super::error::ErrorBody),
    ))]
pub async fn post(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: Result<Query<FitQuery>, QueryRejection>,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    accept::negotiate(&headers, &["application/json"])?;
    let Query(query) = query.map_err(|r| {
        let msg = r.body_text();
        ApiError::Validation(ValidationError::new(
            "model",
            msg.trim_start_matches("Failed to deserialize query string: "),
        ))
    })?;
    let input = parse(&headers, &query, &body?)?;
    // Inside the compute limit; a timeout or a client gone raises the flag and the fit stops
    // at its next operating point or family.
    let doc = compute(&state, move |flag| match input {
        Input::Csv(text, model) => fit_csv_cancellable(&text, model, &flag),
        Input::Rows(req) => fit_rows_cancellable(&req.measurements, req.model, &flag),
    })
    .await??;
    let body = body::stream(move |w| serde_json::to_writer(w, &doc).map_err(json_error));
    Ok((negotiated_headers("application/json", None), body).into_response())
}
