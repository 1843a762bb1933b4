//! The one answer hyper writes itself: when a request cannot be parsed as HTTP/1.1 at all (a bad request line, a
//! header with invalid bytes, `Content-Length: -4`), hyper answers 400 (414, 431) with an empty body before any
//! service runs. [`JsonParseErrors`] wraps the connection and gives those answers the service's JSON error body,
//! so every 4xx a client sees has one shape.
//!
//! hyper's automatic answer is recognised by what no answer of the service has: an error status with no
//! `content-type` header (every [`super::ApiError`] carries `application/json`). The connection reports that it
//! cannot write vectored, so hyper hands each answer's head to one `poll_write` as one buffer.

use std::pin::Pin;
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

use super::error::{ApiError, ErrorCode};

/// A connection whose automatic parse-error answers get a JSON body.
#[derive(Debug)]
pub struct JsonParseErrors<S> {
    inner: S,
    /// A replacement being written: its bytes, how many are written, and the length of the buffer it replaces.
    pending: Option<(Vec<u8>, usize, usize)>,
}

impl<S> JsonParseErrors<S> {
    pub fn new(inner: S) -> Self {
        Self { inner, pending: None }
    }
}

/// The JSON answer for hyper's automatic answer `head`, or `None` when `head` is not one.
fn replacement(head: &[u8]) -> Option<Vec<u8>> {
    let text = std::str::from_utf8(head).ok()?;
    let (status_line, rest) = text.split_once("\r\n")?;
    let (code, message) = match status_line.get(..13)? {
        "HTTP/1.1 400 " => (
            ErrorCode::MalformedRequest,
            "the request is not valid HTTP/1.1: a malformed request line, header or Content-Length",
        ),
        "HTTP/1.1 414 " => (ErrorCode::TooLarge, "the request target (URI) is too long"),
        "HTTP/1.1 431 " => (ErrorCode::TooLarge, "the request's headers are too large"),
        _ => return None,
    };
    let headers = rest.strip_suffix("\r\n\r\n").or_else(|| (rest == "\r\n").then_some(""))?;
    if headers.contains("\r\n\r\n") || headers.to_ascii_lowercase().contains("content-type:") {
        return None;
    }
    let date = headers.split("\r\n").find(|h| h.to_ascii_lowercase().starts_with("date:"));
    let body = ApiError::new(code, message).body_json();
    let mut out = format!(
        "{status_line}\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n",
        body.len()
    );
    if let Some(date) = date {
        out.push_str(date);
        out.push_str("\r\n");
    }
    out.push_str("\r\n");
    out.push_str(&body);
    Some(out.into_bytes())
}

impl<S: AsyncRead + Unpin> AsyncRead for JsonParseErrors<S> {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for JsonParseErrors<S> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        let this = &mut *self;
        if this.pending.is_none() {
            if let Some(bytes) = replacement(buf) {
                this.pending = Some((bytes, 0, buf.len()));
            }
        }
        let Some((bytes, written, replaced)) = this.pending.as_mut() else {
            return Pin::new(&mut this.inner).poll_write(cx, buf);
        };
        while *written < bytes.len() {
            match Pin::new(&mut this.inner).poll_write(cx, &bytes[*written..]) {
                Poll::Ready(Ok(0)) => return Poll::Ready(Err(std::io::ErrorKind::WriteZero.into())),
                Poll::Ready(Ok(n)) => *written += n,
                Poll::Ready(Err(err)) => return Poll::Ready(Err(err)),
                Poll::Pending => return Poll::Pending,
            }
        }
        let replaced = *replaced;
        this.pending = None;
        Poll::Ready(Ok(replaced))
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn is_write_vectored(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::replacement;

    #[test]
    fn only_bodiless_error_heads_are_replaced() {
        let auto = b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\ndate: Mon, 01 Jan 2026 00:00:00 GMT\r\n\r\n";
        let json = String::from_utf8(replacement(auto).unwrap()).unwrap();
        let (head, body) = json.split_once("\r\n\r\n").unwrap();
        assert!(head.starts_with("HTTP/1.1 400 Bad Request\r\n"), "{head}");
        assert!(head.contains("content-type: application/json") && head.contains("date: Mon"), "{head}");
        assert!(head.contains(&format!("content-length: {}", body.len())), "{head}");
        let value: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(value["error"]["code"], "malformed_request");
        let ours = b"HTTP/1.1 400 Bad Request\r\ncontent-type: application/json\r\ncontent-length: 2\r\n\r\n";
        assert!(replacement(ours).is_none());
        assert!(replacement(b"HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n").is_none());
        assert!(replacement(b"HTTP/1.1 400 Bad Request\r\ncontent-length: 2\r\n\r\n{}").is_none());
        assert!(replacement(b"{\"results\": []}").is_none());
        let large = String::from_utf8(replacement(b"HTTP/1.1 431 Request Header Fields Too Large\r\n\r\n").unwrap());
        assert!(large.unwrap().contains("\"too_large\""));
    }
}
