//! `GET /`: the web page, one self-contained HTML document built once from the files under `web/` embedded in the
//! binary (the CSS and the script inlined, nothing fetched from anywhere else).
//!
//! The page talks only to this service's own routes (`GET /v1/models`, `GET /openapi.yaml`,
//! `POST /v1/diagnose/files`). Its Content-Security-Policy allows exactly the inlined style and script (by their
//! SHA-256), same-origin requests, and nothing else: no other script runs, even if some text were ever inserted as
//! markup.

use std::sync::OnceLock;

use axum::http::{header, HeaderValue};
use axum::response::IntoResponse;
use sha2::{Digest, Sha256};

const INDEX_HTML: &str = include_str!("../../web/index.html");
const APP_CSS: &str = include_str!("../../web/app.css");
const APP_JS: &str = include_str!("../../web/app.js");
const CSS_SLOT: &str = "/*APP_CSS*/";
const JS_SLOT: &str = "/*APP_JS*/";

/// The page and its Content-Security-Policy.
#[derive(Debug)]
pub struct Page {
    pub html: String,
    pub content_security_policy: String,
}

/// The page, built on first use.
pub fn page() -> &'static Page {
    static PAGE: OnceLock<Page> = OnceLock::new();
    PAGE.get_or_init(|| Page {
        html: INDEX_HTML.replacen(CSS_SLOT, APP_CSS, 1).replacen(JS_SLOT, APP_JS, 1),
        content_security_policy: format!(
            "default-src 'none'; script-src 'sha256-{}'; style-src 'sha256-{}'; connect-src 'self'; img-src 'self' data:; \
             base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
            base64(&Sha256::digest(APP_JS.as_bytes())),
            base64(&Sha256::digest(APP_CSS.as_bytes()))
        ),
    })
}

/// `GET /`.
pub async fn index() -> impl IntoResponse {
    let page = page();
    let csp = HeaderValue::from_str(&page.content_security_policy)
        .unwrap_or_else(|_| HeaderValue::from_static("default-src 'none'"));
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static("text/html; charset=utf-8")),
            (header::CONTENT_SECURITY_POLICY, csp),
            (header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        page.html.as_str(),
    )
}

/// Standard base64 with padding (RFC 4648), the form a CSP hash source takes.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (input, expected) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(input.as_bytes()), expected);
        }
    }

    /// The page is whole: both slots filled once, nothing that would end the inlined script or style early, no
    /// reference to anything outside the service.
    #[test]
    fn the_page_inlines_its_style_and_script_and_fetches_nothing_outside() {
        let page = page();
        assert!(!page.html.contains(CSS_SLOT) && !page.html.contains(JS_SLOT));
        assert!(page.html.contains(APP_CSS) && page.html.contains(APP_JS));
        assert!(!APP_JS.contains("</script") && !APP_CSS.contains("</style"));
        for outside in ["http://", "https://", "//fonts", "@import", "url("] {
            assert!(!APP_CSS.contains(outside), "app.css: {outside}");
            assert!(!APP_JS.contains(outside), "app.js: {outside}");
        }
        assert!(!INDEX_HTML.contains("http://") && !INDEX_HTML.contains("https://") && !INDEX_HTML.contains(" src="));
        let hash = base64(&Sha256::digest(APP_JS.as_bytes()));
        assert!(page.content_security_policy.contains(&format!("script-src 'sha256-{hash}'")));
    }
}
