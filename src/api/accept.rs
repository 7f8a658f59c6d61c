//! Content negotiation on `Accept` and checks of `Content-Type`.

use axum::http::{HeaderMap, header};

use super::ApiError;

/// The media type of `Content-Type` without parameters, lower case.
pub fn content_type(headers: &HeaderMap) -> Option<String> {
    let v = headers.get(header::CONTENT_TYPE)?.to_str().ok()?;
    Some(
        v.split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase(),
    )
}

pub fn is_json(media: &str) -> bool {
    media == "application/json" || (media.starts_with("application/") && media.ends_with("+json"))
}

/// Picks one of `offered` (most preferred first) by the client's `Accept` header with
/// q-values; no header means the first offer.
pub fn negotiate(headers: &HeaderMap, offered: &[&'static str]) -> Result<&'static str, ApiError> {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else {
        return Ok(offered[0]);
    };
    let mut best: Option<(f32, usize, &'static str)> = None;
    for range in accept.split(',') {
        let mut parts = range.split(';');
        let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let q = parts
            .filter_map(|p| {
                p.trim()
                    .strip_prefix("q=")
                    .and_then(|q| q.parse::<f32>().ok())
            })
            .next()
            .unwrap_or(1.0);
        if q <= 0.0 {
            continue;
        }
        for (rank, offer) in offered.iter().enumerate() {
            let (ty, _) = offer.split_once('/').unwrap_or((offer, ""));
            let matches = media == *offer || media == "*/*" || media == format!("{ty}/*");
            let better = best.is_none_or(|(bq, br, _)| q > bq || (q == bq && rank < br));
            if matches && better {
                best = Some((q, rank, offer));
            }
        }
    }
    best.map(|(_, _, o)| o)
        .ok_or(ApiError::NotAcceptable(offered_list(offered)))
}

fn offered_list(offered: &[&'static str]) -> &'static str {
    if offered == ["text/csv"] {
        // `GET /api/v1/datasets/bench-default` (its 406 named JSON, which it never sends).
        "text/csv"
    } else if offered.contains(&"text/csv") {
        "application/json or text/csv"
    } else if offered.contains(&"text/event-stream") {
        "text/event-stream"
    } else {
        "application/json"
    }
}
