//! The dashboard files from `static/`, embedded in the binary.

use axum::http::{Uri, header};
use axum::response::{IntoResponse, Response};
use rust_embed::Embed;

use super::ApiError;

#[derive(Embed)]
#[folder = "static/"]
struct Dashboard;

/// `GET /` and any other path outside the API: an embedded file or 404. Paths are looked up
/// in the embedded set only; `..`, backslashes and empty segments never reach it.
pub async fn get(uri: Uri) -> Response {
    let path = uri.path().trim_start_matches('/');
    let path = if path.is_empty() || path.ends_with('/') {
        format!("{path}index.html")
    } else {
        path.to_string()
    };
    let safe = !path
        .split('/')
        .any(|seg| seg.is_empty() || seg == "." || seg == "..")
        && !path.contains('\\');
    match Dashboard::get(&path).filter(|_| safe) {
        Some(file) => {
            let mime = file.metadata.mimetype().to_string();
            ([(header::CONTENT_TYPE, mime)], file.data).into_response()
        }
        None => ApiError::NotFound.into_response(),
    }
}
