//! Middleware: load shedding, the request timeout, request ids, panics as 500 JSON, unknown
//! query parameters.

use std::sync::atomic::{AtomicU64, Ordering};

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;

use tokio::sync::Semaphore;
use tower_http::compression::Predicate;
use tower_http::request_id::{MakeRequestId, RequestId};

use super::{ApiError, AppState};

/// Sheds the request with 503 when every slot is taken. The slot is held by the answer's
/// body, so it is free only once the answer is sent or its client is gone. (tower's
/// `ConcurrencyLimit` + `LoadShed` free the slot when the answer's head is ready, which
/// let clients that never read pin any number of answers; hence this one.) A live run's
/// socket holds a slot only for its upgrade handshake.
pub async fn shed(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let Ok(permit) = state.requests.clone().try_acquire_owned() else {
        return ApiError::Overloaded.into_response();
    };
    next.run(req)
        .await
        .map(|inner| Body::new(super::body::Holding::new(inner, permit)))
}

/// Compress an answer only while at most `limit` requests are in flight (this one included):
/// gzip of a fig-8 answer costs several times its simulation, so under load the CPU goes to
/// answering and the answers go out as they are (identity is always acceptable, RFC 9110
/// §12.5.3); a lightly loaded server compresses everything. `limit` is
/// `--compress-max-in-flight` (default: the number of cores).
#[derive(Clone)]
pub struct NotBusy {
    pub requests: Arc<Semaphore>,
    pub max: usize,
    pub limit: usize,
}

impl Predicate for NotBusy {
    fn should_compress<B: http_body::Body>(&self, _: &axum::http::Response<B>) -> bool {
        self.max.saturating_sub(self.requests.available_permits()) <= self.limit
    }
}

/// tower's `Timeout` over the handler (the answer's head); a stalled body transfer is the
/// write timeout's (`server.rs`).
pub fn timeout_answer(timeout_s: f64) -> ApiError {
    ApiError::Timeout { timeout_s }
}

/// `x-request-id`: the client's if it sent one, else a process-wide counter.
#[derive(Clone, Default)]
pub struct CountingRequestId;

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl MakeRequestId for CountingRequestId {
    fn make_request_id<B>(&mut self, _req: &axum::http::Request<B>) -> Option<RequestId> {
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{:08x}-{id:08}", std::process::id()))
            .ok()
            .map(RequestId::new)
    }
}

/// A handler panic: logged, answered with a 500 body that carries no internals.
pub fn panic_response(err: Box<dyn std::any::Any + Send + 'static>) -> axum::http::Response<Body> {
    let detail = err
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| err.downcast_ref::<&str>().copied())
        .unwrap_or("panic");
    ApiError::Internal(format!("handler panicked: {detail}")).into_response()
}

pub async fn not_found() -> ApiError {
    ApiError::NotFound
}

pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}

/// A query parameter the route does not take is refused (422 naming it), not ignored:
/// `POST /api/v1/simulations?format=csv` answered JSON as if it had not been asked. The
/// parameters a route takes are its spec's ([`super::openapi::query_params`]); their values
/// are the handlers' to check.
pub async fn known_query(
    path: Option<axum::extract::MatchedPath>,
    req: Request,
    next: Next,
) -> Response {
    if let (Some(path), Some(query)) = (path, req.uri().query())
        && let Some(known) = super::openapi::query_params(req.method().as_str(), path.as_str())
        && let Some(unknown) = query
            .split('&')
            .filter(|pair| !pair.is_empty())
            .map(|pair| pair.split_once('=').map_or(pair, |(k, _)| k))
            .find(|k| !known.iter().any(|n| n == k))
    {
        let takes = if known.is_empty() {
            "this route takes no query parameters".to_string()
        } else {
            format!("this route takes {}", known.join(", "))
        };
        return ApiError::Validation(crate::error::ValidationError::new(
            unknown,
            format!("unknown query parameter; {takes}"),
        ))
        .into_response();
    }
    next.run(req).await
}
