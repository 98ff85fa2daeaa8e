//! Who may use the server: the `Host` check (DNS rebinding), the `Origin` check
//! (other web pages), the bearer token, and the headers that keep the page to itself.
//!
//! A loopback server without a token is reachable by every process of this machine, which
//! is intended, and by every web page the user's browser shows, which is not: a page can
//! make its own host name resolve to 127.0.0.1 after it has loaded (DNS rebinding), and its
//! requests then reach the server as if they were the server's own. Such a page cannot
//! choose the `Host` header the browser sends (it is the page's own name), so on loopback
//! without a token only loopback names are answered. A page of another origin that merely
//! sends requests (no rebinding) cannot read the answers (no CORS headers are ever sent)
//! but could still change state with a POST, so a state-changing request that carries a
//! foreign `Origin` is refused everywhere. Clients that are not browsers send no `Origin`
//! and are not affected.

use super::ApiError;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::net::IpAddr;
use subtle::ConstantTimeEq;

/// The page's policy: its own scripts, styles, images and connections only, no plugins,
/// no framing, forms only to itself. Images may also be `data:` URLs, for the page's empty
/// icon (`<link rel="icon" href="data:,">`, which spares the browser a request that would
/// 404). The same header goes on every response (the API's
/// JSON included), so no answer of the server can be framed or run as a document of
/// another kind.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'none'; script-src 'self'; \
     style-src 'self'; img-src 'self' data:; connect-src 'self'; base-uri 'none'; \
     form-action 'self'; frame-ancestors 'none'";

/// The names a loopback server answers to without being told: the loopback host names
/// the browser sends for `http://localhost:PORT/`, `http://127.0.0.1:PORT/` and
/// `http://[::1]:PORT/`.
const LOOPBACK_NAMES: [&str; 3] = ["localhost", "127.0.0.1", "::1"];

/// `name[:port]` of a `Host` header or an origin, the name lower-cased and IPv6 literals
/// without their brackets.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Authority {
    name: String,
    port: Option<u16>,
}

impl Authority {
    /// As an entry of the names the server answers to: the same name, and the same port if
    /// the entry names one (an entry without a port admits every port).
    fn admits(&self, other: &Authority) -> bool {
        self.name == other.name && self.port.is_none_or(|p| Some(p) == other.port)
    }

    fn parse(text: &str) -> Option<Authority> {
        let text = text.trim();
        let (name, port) = if let Some(rest) = text.strip_prefix('[') {
            let (name, after) = rest.split_once(']')?;
            let port = match after {
                "" => None,
                p => Some(p.strip_prefix(':')?),
            };
            (name, port)
        } else {
            match text.rsplit_once(':') {
                Some((name, port)) => (name, Some(port)),
                None => (text, None),
            }
        };
        if name.is_empty() || name.contains(['/', '@', ' ', '[', ']']) {
            return None;
        }
        let port = match port {
            Some(p) => Some(p.parse::<u16>().ok()?),
            None => None,
        };
        Some(Authority {
            name: name.to_ascii_lowercase(),
            port,
        })
    }
}

/// An `--allowed-host` value that is not a host name with an optional port.
#[derive(Debug, thiserror::Error)]
#[error("--allowed-host {0:?}: expected a host name or IP address with an optional port, like `lab.example` or `lab.example:8080`")]
pub struct BadAllowedHost(String);

/// What the server checks before a request reaches its handler.
#[derive(Debug, Clone)]
pub struct AccessPolicy {
    /// Check `Host` (loopback without a token).
    check_host: bool,
    /// The names `Host` may carry when checked: loopback names, the address listened on,
    /// `--allowed-host`.
    answered: Vec<Authority>,
    /// `--allowed-host` alone: the other origins whose pages may change state.
    allowed: Vec<Authority>,
    /// The bearer token of every `/api` route but `/api/health` (never empty).
    token: Option<String>,
}

impl AccessPolicy {
    /// The policy of a server listening on `listen` with `token` and these `--allowed-host`
    /// values. The `Host` check is on when the address is loopback and there is no token:
    /// with a token the token guards the API (a rebinding page does not know it), and off
    /// loopback the server is meant to be reached by names this code cannot know.
    pub fn new(
        listen: IpAddr,
        token: Option<String>,
        allowed_hosts: &[String],
    ) -> Result<Self, BadAllowedHost> {
        let token = token.filter(|t| !t.is_empty());
        let allowed = allowed_hosts
            .iter()
            .map(|h| Authority::parse(h).ok_or_else(|| BadAllowedHost(h.clone())))
            .collect::<Result<Vec<_>, _>>()?;
        let mut answered: Vec<Authority> = LOOPBACK_NAMES
            .iter()
            .map(|n| n.to_string())
            .chain(std::iter::once(listen.to_string()))
            .map(|name| Authority { name, port: None })
            .collect();
        answered.extend(allowed.iter().cloned());
        Ok(AccessPolicy {
            check_host: listen.is_loopback() && token.is_none(),
            answered,
            allowed,
            token,
        })
    }

    /// The bearer token, if any (never empty).
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// Whether `Host` is checked.
    pub fn checks_host(&self) -> bool {
        self.check_host
    }

    /// `None` when the request may go on, else the error to answer.
    fn refusal(
        &self,
        method: &Method,
        path: &str,
        headers: &HeaderMap,
        uri_host: Option<&str>,
    ) -> Option<ApiError> {
        // HTTP/1.1 carries the authority in `Host`, HTTP/2 in the URI. A request with
        // neither comes from no browser (browsers always send one) and so cannot be a
        // rebinding.
        let host = headers
            .get(header::HOST)
            .map(|v| v.to_str().unwrap_or("\u{fffd}").to_string())
            .or_else(|| uri_host.map(str::to_string));
        let authority = host.as_deref().map(Authority::parse);
        if self.check_host {
            if let Some(authority) = &authority {
                let known = authority
                    .as_ref()
                    .is_some_and(|a| self.answered.iter().any(|e| e.admits(a)));
                if !known {
                    return Some(host_not_allowed(host.as_deref().unwrap_or_default()));
                }
            }
        }
        if !matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS) {
            if let Some(origin) = headers.get(header::ORIGIN) {
                let origin = origin.to_str().unwrap_or("\u{fffd}");
                let own = authority.flatten();
                if !self.origin_allowed(origin, own.as_ref()) {
                    return Some(origin_not_allowed(origin, method, path));
                }
            }
        }
        if let Some(token) = self.token() {
            if path.starts_with("/api") && path != "/api/health" {
                let given = headers
                    .get(header::AUTHORIZATION)
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.strip_prefix("Bearer "));
                let matches =
                    given.is_some_and(|g| bool::from(g.as_bytes().ct_eq(token.as_bytes())));
                if !matches {
                    return Some(ApiError::unauthorized());
                }
            }
        }
        None
    }

    /// An origin is the server's own when it names the authority the request was sent to
    /// (what a browser sends for the server's own page), or allowed when its name is an
    /// `--allowed-host`. `null` (sandboxed frames, files) is neither.
    fn origin_allowed(&self, origin: &str, own: Option<&Authority>) -> bool {
        let Some(rest) = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"))
        else {
            return false;
        };
        let Some(authority) = Authority::parse(rest) else {
            return false;
        };
        own.is_some_and(|own| *own == authority)
            || self.allowed.iter().any(|e| e.admits(&authority))
    }
}

fn host_not_allowed(host: &str) -> ApiError {
    ApiError::new(
        StatusCode::FORBIDDEN,
        "host_not_allowed",
        format!(
            "this server listens on loopback without a token and answers only to localhost, \
             127.0.0.1 and [::1], not to Host {host:?}: a web page can make any name resolve \
             to 127.0.0.1 (DNS rebinding); if the name is yours, start the server with \
             --allowed-host NAME"
        ),
    )
}

fn origin_not_allowed(origin: &str, method: &Method, path: &str) -> ApiError {
    ApiError::new(
        StatusCode::FORBIDDEN,
        "origin_not_allowed",
        format!(
            "{method} {path} from a web page of origin {origin:?} is refused: only the \
             server's own page (or one on a name given by --allowed-host) may change its \
             state; clients that send no Origin (curl, scripts) are not affected"
        ),
    )
}

/// The `Host`, `Origin` and token checks, on every route (the page, the API, its event
/// streams and the fallbacks alike).
pub async fn check_access(
    State(policy): State<AccessPolicy>,
    req: Request,
    next: Next,
) -> Response {
    let refusal = policy.refusal(
        req.method(),
        req.uri().path(),
        req.headers(),
        req.uri().authority().map(|a| a.as_str()),
    );
    match refusal {
        None => next.run(req).await,
        Some(error) => {
            let unauthorized = error.status == StatusCode::UNAUTHORIZED;
            let mut response = error.into_response();
            if unauthorized {
                response
                    .headers_mut()
                    .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            }
            response
        }
    }
}

/// The headers on every response: the content security policy, no MIME sniffing, no
/// framing, no referrer, and other origins may not embed the answers.
pub async fn security_headers(req: Request, next: Next) -> Response {
    let mut response = next.run(req).await;
    let headers = response.headers_mut();
    for (name, value) in [
        (header::CONTENT_SECURITY_POLICY, CONTENT_SECURITY_POLICY),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::REFERRER_POLICY, "no-referrer"),
        (
            header::HeaderName::from_static("cross-origin-resource-policy"),
            "same-origin",
        ),
    ] {
        headers.insert(name, HeaderValue::from_static(value));
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(listen: &str, token: Option<&str>, allowed: &[&str]) -> AccessPolicy {
        AccessPolicy::new(
            listen.parse().unwrap(),
            token.map(str::to_string),
            &allowed.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
        .unwrap()
    }

    fn request(host: Option<&str>, origin: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        if let Some(host) = host {
            h.insert(header::HOST, HeaderValue::from_str(host).unwrap());
        }
        if let Some(origin) = origin {
            h.insert(header::ORIGIN, HeaderValue::from_str(origin).unwrap());
        }
        h
    }

    fn code(
        p: &AccessPolicy,
        method: Method,
        path: &str,
        host: Option<&str>,
        origin: Option<&str>,
    ) -> Option<String> {
        let headers = request(host, origin);
        p.refusal(&method, path, &headers, None)
            .map(|e| e.code.to_string())
    }

    #[test]
    fn authorities_parse_like_host_headers() {
        let a = |s| Authority::parse(s);
        assert_eq!(
            a("LocalHost:8080"),
            Some(Authority {
                name: "localhost".into(),
                port: Some(8080)
            })
        );
        assert_eq!(
            a("[::1]:80"),
            Some(Authority {
                name: "::1".into(),
                port: Some(80)
            })
        );
        assert_eq!(
            a("[::1]"),
            Some(Authority {
                name: "::1".into(),
                port: None
            })
        );
        assert_eq!(
            a("lab.example"),
            Some(Authority {
                name: "lab.example".into(),
                port: None
            })
        );
        for bad in [
            "", ":80", "a:b", "[::1", "[::1]x", "a b", "u@h:1", "h:99999",
        ] {
            assert_eq!(a(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn loopback_without_a_token_answers_loopback_names_only() {
        let p = policy("127.0.0.1", None, &[]);
        for host in [
            "localhost:8080",
            "127.0.0.1:8080",
            "[::1]:8080",
            "LOCALHOST",
            "127.0.0.1",
        ] {
            assert_eq!(code(&p, Method::GET, "/", Some(host), None), None, "{host}");
        }
        for host in [
            "evil.example:8080",
            "localhost.evil.example",
            "127.0.0.1.nip.io:8080",
            "",
            "[::1",
        ] {
            assert_eq!(
                code(&p, Method::GET, "/api/runs", Some(host), None).as_deref(),
                Some("host_not_allowed"),
                "{host}"
            );
        }
        // No Host at all: no browser sent it.
        assert_eq!(code(&p, Method::GET, "/", None, None), None);
    }

    #[test]
    fn allowed_hosts_are_answered_and_may_post() {
        let p = policy("127.0.0.1", None, &["lab.example", "box.example:9000"]);
        assert_eq!(
            code(&p, Method::GET, "/", Some("lab.example:8080"), None),
            None
        );
        assert_eq!(
            code(&p, Method::GET, "/", Some("box.example:9000"), None),
            None
        );
        assert_eq!(
            code(&p, Method::GET, "/", Some("box.example:9001"), None).as_deref(),
            Some("host_not_allowed")
        );
        assert_eq!(
            code(
                &p,
                Method::POST,
                "/api/runs",
                Some("127.0.0.1:8080"),
                Some("http://lab.example:3000")
            ),
            None
        );
        assert!(AccessPolicy::new("127.0.0.1".parse().unwrap(), None, &["a/b".into()]).is_err());
    }

    #[test]
    fn a_state_change_from_another_origin_is_refused() {
        let p = policy("127.0.0.1", None, &[]);
        let host = Some("127.0.0.1:8080");
        assert_eq!(
            code(
                &p,
                Method::POST,
                "/api/runs",
                host,
                Some("http://127.0.0.1:8080")
            ),
            None
        );
        assert_eq!(code(&p, Method::POST, "/api/runs", host, None), None);
        for origin in [
            "http://evil.example:8080",
            "http://localhost:8080",
            "http://127.0.0.1:3000",
            "null",
            "file://",
        ] {
            assert_eq!(
                code(&p, Method::POST, "/api/runs", host, Some(origin)).as_deref(),
                Some("origin_not_allowed"),
                "{origin}"
            );
            assert_eq!(
                code(&p, Method::DELETE, "/api/runs/r1", host, Some(origin)).as_deref(),
                Some("origin_not_allowed"),
                "{origin}"
            );
        }
        // Reading is left to the browser's same-origin policy (no CORS headers are sent).
        assert_eq!(
            code(
                &p,
                Method::GET,
                "/api/runs",
                host,
                Some("http://evil.example")
            ),
            None
        );
    }

    #[test]
    fn with_a_token_the_token_guards_and_origins_are_still_checked() {
        let p = policy("127.0.0.1", Some("s3cret"), &[]);
        assert!(!p.checks_host());
        let mut h = request(Some("evil.example:8080"), None);
        assert_eq!(
            p.refusal(&Method::GET, "/api/runs", &h, None)
                .map(|e| e.code),
            Some("unauthorized")
        );
        h.insert(
            header::AUTHORIZATION,
            HeaderValue::from_static("Bearer s3cret"),
        );
        assert!(p.refusal(&Method::GET, "/api/runs", &h, None).is_none());
        h.insert(
            header::AUTHORIZATION,
            HeaderValue::from_static("Bearer s3cre"),
        );
        assert!(p.refusal(&Method::GET, "/api/runs", &h, None).is_some());
        assert_eq!(
            code(&p, Method::GET, "/api/health", Some("x.example"), None),
            None
        );
        assert_eq!(
            code(
                &p,
                Method::POST,
                "/api/runs",
                Some("127.0.0.1:1"),
                Some("http://evil.example")
            )
            .as_deref(),
            Some("origin_not_allowed")
        );
        // Off loopback the host is not checked (a token is required there).
        assert!(!policy("0.0.0.0", Some("t"), &[]).checks_host());
    }
}
