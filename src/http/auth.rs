//! Bearer-token guard of the admin routes, compared in constant time.

use axum::extract::{Request, State};
use axum::http::header::AUTHORIZATION;
use axum::middleware::Next;
use axum::response::Response;
use subtle::ConstantTimeEq;

use super::error::ApiError;
use super::state::AppState;

/// Let the request through only with `Authorization: Bearer <SPALL_ADMIN_TOKEN>` (the scheme in any case, RFC 7235).
pub async fn require_admin(State(state): State<AppState>, request: Request, next: Next) -> Result<Response, ApiError> {
    let Some(expected) = state.admin_token.as_deref() else {
        return Err(ApiError::forbidden(
            "admin routes are disabled: start the service with SPALL_ADMIN_TOKEN (or --admin-token, or \
             SPALL_ADMIN_TOKEN_FILE) set to a secret, then send it as 'Authorization: Bearer <token>'",
        ));
    };
    let presented = request.headers().get(AUTHORIZATION).and_then(|v| v.to_str().ok()).and_then(bearer_token);
    match presented {
        None => Err(ApiError::unauthorized("admin routes need the header 'Authorization: Bearer <token>'")),
        Some(token) if tokens_match(token, expected.expose()) => Ok(next.run(request).await),
        Some(_) => Err(ApiError::unauthorized("the admin token is wrong")),
    }
}

/// The token of a `Bearer` credential: the scheme is case-insensitive, one or more spaces follow it.
pub fn bearer_token(value: &str) -> Option<&str> {
    let (scheme, token) = value.trim().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim()).filter(|t| !t.is_empty())
}

/// Constant-time in the token's content; the length is compared first, which leaks only the length.
pub fn tokens_match(presented: &str, expected: &str) -> bool {
    presented.len() == expected.len() && bool::from(presented.as_bytes().ct_eq(expected.as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::{bearer_token, tokens_match};

    #[test]
    fn only_the_exact_token_matches() {
        assert!(tokens_match("s3cret", "s3cret"));
        assert!(!tokens_match("s3cres", "s3cret"));
        assert!(!tokens_match("s3cre", "s3cret"));
        assert!(!tokens_match("", "s3cret"));
    }

    #[test]
    fn the_scheme_is_case_insensitive() {
        for value in ["Bearer x", "bearer x", "BEARER x", "bEaReR   x", " Bearer x "] {
            assert_eq!(bearer_token(value), Some("x"), "{value}");
        }
        for value in ["Basic x", "Bearer", "Bearer ", "Bearerx", "x"] {
            assert_eq!(bearer_token(value), None, "{value}");
        }
    }
}
