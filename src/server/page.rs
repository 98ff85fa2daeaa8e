//! The web page (`web/`), embedded in the binary so `lcsim serve` shows it from any
//! working directory and offline: `GET /` and its script and style sheet. Plain HTML, CSS
//! and JavaScript, no build step, no third-party code.

use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, MethodRouter};

/// `web/index.html`.
pub const INDEX_HTML: &str = include_str!("../../web/index.html");
/// `web/app.js`.
pub const APP_JS: &str = include_str!("../../web/app.js");
/// `web/style.css`.
pub const STYLE_CSS: &str = include_str!("../../web/style.css");

fn asset(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        body,
    )
        .into_response()
}

/// The page's routes (outside `/api`, so not in the OpenAPI document): `/` (and
/// `/index.html`), `/app.js`, `/style.css`.
pub fn page_routes<S: Clone + Send + Sync + 'static>() -> Vec<(&'static str, MethodRouter<S>)> {
    vec![
        (
            "/",
            get(|| async { asset(INDEX_HTML, "text/html; charset=utf-8") }),
        ),
        (
            "/index.html",
            get(|| async { asset(INDEX_HTML, "text/html; charset=utf-8") }),
        ),
        (
            "/app.js",
            get(|| async { asset(APP_JS, "text/javascript; charset=utf-8") }),
        ),
        (
            "/style.css",
            get(|| async { asset(STYLE_CSS, "text/css; charset=utf-8") }),
        ),
    ]
}
