//! Middleware: load shedding with a request timeout, request ids, panics as 500 JSON.

use std::sync::atomic::{AtomicU64, Ordering};

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tower_http::request_id::{MakeRequestId, RequestId};

use super::{ApiError, AppState};

/// Sheds the request with 503 when every slot is taken; otherwise runs it under the
/// configured timeout. A live run's socket holds a slot only for its upgrade handshake.
pub async fn shed_and_time_out(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Response {
    let Ok(_permit) = state.requests.clone().try_acquire_owned() else {
        return ApiError::Overloaded.into_response();
    };
    let timeout = state.config.request_timeout;
    match tokio::time::timeout(timeout, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => ApiError::Timeout {
            timeout_s: timeout.as_secs_f64(),
        }
        .into_response(),
    }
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
