//! Every route of the service in one place (CONTRACT.md REST + WebSocket).

use std::time::Duration;

use axum::BoxError;
use axum::Router;
use axum::error_handling::HandleErrorLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::{HeaderName, HeaderValue, Method, Request, header};
use axum::routing::{get, post};
use tower::ServiceBuilder;
use tower::timeout::TimeoutLayer;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::predicate::{DefaultPredicate, Predicate};
use tower_http::compression::{CompressionLayer, CompressionLevel};
use tower_http::cors::{AllowOrigin, Any, CorsLayer};
use tower_http::request_id::{PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};

use super::{
    AppState, assets, batches, comparisons, cycles, datasets, defaults, fits, health, layers, live,
    openapi, simulations,
};

const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

pub fn app(state: AppState) -> Router {
    let rest = Router::new()
        .route("/api/v1/health", get(health::get))
        .route("/api/v1/defaults", get(defaults::get))
        .route("/api/v1/simulations", post(simulations::post))
        .route("/api/v1/comparisons", post(comparisons::post))
        .route("/api/v1/fits", post(fits::post))
        .route("/api/v1/batches", post(batches::post))
        .route(
            "/api/v1/batches/{id}",
            get(batches::get).delete(batches::delete),
        )
        .route("/api/v1/batches/{id}/events", get(batches::events))
        .route(
            "/api/v1/datasets/bench-default",
            get(datasets::bench_default),
        )
        .route("/api/v1/cycles", get(cycles::list))
        .route("/api/v1/cycles/{name}", get(cycles::get))
        .route("/openapi.json", get(openapi::get))
        .merge(openapi::swagger_ui())
        .route_layer(axum::middleware::from_fn(layers::known_query))
        .route("/api/v1/{*rest}", get(layers::not_found))
        .fallback(assets::get)
        // zstd when the client offers it (browsers do), else gzip; fastest levels: a fig-8
        // answer (900 kB of JSON) compresses in about 2 ms (zstd) or 6 ms (gzip) instead of
        // 14-50 ms at the default levels, which would make compression the bulk of a request;
        // and only while the server is not busy (`layers::NotBusy`). Streamed answers are
        // compressed chunk by chunk as they are written.
        .layer(
            CompressionLayer::new()
                .quality(CompressionLevel::Fastest)
                .compress_when(DefaultPredicate::new().and(layers::NotBusy {
                    requests: state.requests.clone(),
                    max: state.config.max_concurrent_requests,
                    limit: state.config.compress_max_in_flight,
                })),
        );
    let live = Router::new().route("/api/v1/simulations/live", get(live::upgrade));

    let cors = cors(&state.config.cors_origins);
    let timeout_s = state.config.request_timeout.as_secs_f64();
    let middleware = ServiceBuilder::new()
        .layer(SetRequestIdLayer::new(REQUEST_ID, layers::CountingRequestId))
        .layer(TraceLayer::new_for_http().make_span_with(|req: &Request<_>| {
            let id = req.headers().get(REQUEST_ID).and_then(|v| v.to_str().ok()).unwrap_or("-");
            tracing::info_span!("request", id, method = %req.method(), path = %req.uri().path())
        }).on_response(DefaultOnResponse::new().level(tracing::Level::INFO)))
        .layer(PropagateRequestIdLayer::new(REQUEST_ID))
        .layer(CatchPanicLayer::custom(layers::panic_response))
        .layer(axum::middleware::from_fn_with_state(state.clone(), layers::shed))
        .layer(HandleErrorLayer::new(move |_: BoxError| async move {
            layers::timeout_answer(timeout_s)
        }))
        .layer(TimeoutLayer::new(state.config.request_timeout))
        .layer(DefaultBodyLimit::max(state.config.body_limit_bytes));

    rest.merge(live)
        .method_not_allowed_fallback(layers::method_not_allowed)
        .layer(middleware)
        .layer(cors)
        .with_state(state)
}

/// Empty list: no CORS headers (same origin only); `*`: any origin; else the listed ones.
fn cors(origins: &[String]) -> CorsLayer {
    let base = CorsLayer::new()
        .allow_methods([Method::GET, Method::POST, Method::DELETE])
        .allow_headers([header::CONTENT_TYPE, header::ACCEPT, REQUEST_ID])
        .max_age(Duration::from_secs(600));
    if origins.iter().any(|o| o == "*") {
        base.allow_origin(Any)
    } else {
        let list: Vec<HeaderValue> = origins.iter().filter_map(|o| o.parse().ok()).collect();
        base.allow_origin(AllowOrigin::list(list))
    }
}
