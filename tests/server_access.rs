#![cfg(feature = "sumo")]
//! Who may use a real `lcsim serve`: requests written byte for byte onto a loopback socket,
//! with the `Host` and `Origin` headers a browser sends for a DNS-rebinding page, another
//! site's page, and the server's own page.

mod server_support;
use server_support as common;

use common::ServerProcess;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// A response as read off the socket: status, headers (names lower-cased), body.
struct Reply {
    status: u16,
    headers: Vec<(String, String)>,
    body: String,
}

impl Reply {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("{e}: {}", self.body))
    }
}

/// One HTTP/1.1 request with exactly these headers. Reads the head, then the body when it
/// has a length (an event stream that is answered 200 is left open and its body unread).
fn send(
    server: &ServerProcess,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&Value>,
) -> Reply {
    let mut stream = TcpStream::connect(server.addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut head = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    for (name, value) in headers {
        head.push_str(&format!("{name}: {value}\r\n"));
    }
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    if !body.is_empty() {
        head.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            body.len()
        ));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes()).unwrap();
    stream.write_all(body.as_bytes()).unwrap();

    let mut bytes = Vec::new();
    let mut buf = [0u8; 4096];
    let head_end = loop {
        let n = stream.read(&mut buf).unwrap();
        assert!(n > 0, "connection closed before the head: {bytes:?}");
        bytes.extend_from_slice(&buf[..n]);
        if let Some(i) = bytes.windows(4).position(|w| w == b"\r\n\r\n") {
            break i;
        }
    };
    let head = String::from_utf8(bytes[..head_end].to_vec()).unwrap();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let mut rest = bytes[head_end + 4..].to_vec();
    let length = headers
        .iter()
        .find(|(n, _)| n == "content-length")
        .map(|(_, v)| v.parse::<usize>().unwrap());
    let chunked = headers
        .iter()
        .any(|(n, v)| n == "transfer-encoding" && v.contains("chunked"));
    let streaming = headers
        .iter()
        .any(|(n, v)| n == "content-type" && v.starts_with("text/event-stream"));
    if let Some(length) = length {
        while rest.len() < length {
            let n = stream.read(&mut buf).unwrap();
            assert!(n > 0);
            rest.extend_from_slice(&buf[..n]);
        }
    } else if chunked && !streaming {
        stream.read_to_end(&mut rest).unwrap();
        rest = dechunk(&rest);
    }
    Reply {
        status,
        headers,
        body: String::from_utf8_lossy(&rest).into_owned(),
    }
}

fn dechunk(mut bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let line_end = bytes.windows(2).position(|w| w == b"\r\n").unwrap();
        let size =
            usize::from_str_radix(std::str::from_utf8(&bytes[..line_end]).unwrap(), 16).unwrap();
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&bytes[line_end + 2..line_end + 2 + size]);
        bytes = &bytes[line_end + 2 + size + 2..];
    }
}

fn run_count(server: &ServerProcess, host: &str) -> u64 {
    let reply = send(server, "GET", "/api/runs?limit=1", &[("Host", host)], None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    reply.json()["total"].as_u64().unwrap()
}

fn wait_final(server: &ServerProcess, host: &str, id: &str) -> Value {
    for _ in 0..6000 {
        let run = send(
            server,
            "GET",
            &format!("/api/runs/{id}"),
            &[("Host", host)],
            None,
        )
        .json();
        if common::is_final(run["status"].as_str().unwrap()) {
            return run;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("run {id} never finished");
}

fn short_run() -> Value {
    json!({"world": "kinematic", "scenario": "paper-medium", "duration_s": 2})
}

#[test]
fn a_loopback_server_without_a_token_answers_only_its_own_names() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(
        &dir.path().join("s.sqlite"),
        &["--allowed-host", "lab.example"],
    );
    let port = server.addr.port();
    let own = format!("127.0.0.1:{port}");

    // A run to follow, launched by a client that sends no Origin (curl, scripts).
    let launched = send(
        &server,
        "POST",
        "/api/runs",
        &[("Host", &own)],
        Some(&short_run()),
    );
    assert_eq!(launched.status, 202, "{}", launched.body);
    let id = launched.json()["id"].as_str().unwrap().to_string();
    let events = format!("/api/runs/{id}/events");

    // A page on evil.example whose name now resolves to 127.0.0.1.
    let evil = format!("evil.example:{port}");
    let evil_origin = format!("http://{evil}");
    for path in [
        "/",
        "/app.js",
        "/api/runs",
        "/api/health",
        "/api/openapi.json",
        events.as_str(),
        "/no/such/route",
    ] {
        let reply = send(
            &server,
            "GET",
            path,
            &[("Host", &evil), ("Origin", &evil_origin)],
            None,
        );
        assert_eq!(
            reply.status, 403,
            "GET {path} with Host {evil}: {}",
            reply.body
        );
        let error = reply.json();
        assert_eq!(error["error"]["code"], "host_not_allowed", "{error}");
        assert!(
            error["error"]["message"]
                .as_str()
                .unwrap()
                .contains("--allowed-host"),
            "{error}"
        );
        assert_eq!(reply.header("access-control-allow-origin"), None);
    }
    let before = run_count(&server, &own);
    let refused = send(
        &server,
        "POST",
        "/api/runs",
        &[("Host", &evil), ("Origin", &evil_origin)],
        Some(&short_run()),
    );
    assert_eq!(refused.status, 403, "{}", refused.body);
    assert_eq!(
        run_count(&server, &own),
        before,
        "a refused POST queues nothing"
    );

    // The loopback names and the allowed one are answered, with or without the port.
    for host in [
        own.clone(),
        format!("localhost:{port}"),
        format!("[::1]:{port}"),
        format!("lab.example:{port}"),
        "localhost".to_string(),
    ] {
        for path in ["/", "/api/runs", events.as_str()] {
            let reply = send(&server, "GET", path, &[("Host", &host)], None);
            assert_eq!(
                reply.status, 200,
                "GET {path} with Host {host}: {}",
                reply.body
            );
        }
    }
    assert_eq!(wait_final(&server, &own, &id)["status"], "succeeded");
}

#[test]
fn a_state_change_from_another_web_page_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(
        &dir.path().join("s.sqlite"),
        &["--allowed-host", "lab.example:7000"],
    );
    let port = server.addr.port();
    let own = format!("127.0.0.1:{port}");
    let own_origin = format!("http://{own}");

    // Another site's page posting straight to 127.0.0.1 (no rebinding: the Host is right).
    let before = run_count(&server, &own);
    for origin in [
        "http://evil.example".to_string(),
        format!("http://localhost:{port}"),
        "http://127.0.0.1:1".to_string(),
        "http://lab.example:7001".to_string(),
        "null".to_string(),
    ] {
        let reply = send(
            &server,
            "POST",
            "/api/runs",
            &[("Host", &own), ("Origin", &origin)],
            Some(&short_run()),
        );
        assert_eq!(reply.status, 403, "Origin {origin}: {}", reply.body);
        assert_eq!(reply.json()["error"]["code"], "origin_not_allowed");
        assert_eq!(reply.header("access-control-allow-origin"), None);
        let sweep = json!({"scenarios": ["paper-medium"], "seeds": [0, 1], "world": "kinematic"});
        let reply = send(
            &server,
            "POST",
            "/api/sweeps",
            &[("Host", &own), ("Origin", &origin)],
            Some(&sweep),
        );
        assert_eq!(reply.status, 403, "Origin {origin}: {}", reply.body);
    }
    assert_eq!(
        run_count(&server, &own),
        before,
        "refused POSTs queue nothing"
    );

    // The server's own page may launch; another page may not cancel what it launched.
    let launched = send(
        &server,
        "POST",
        "/api/runs",
        &[("Host", &own), ("Origin", &own_origin)],
        Some(&short_run()),
    );
    assert_eq!(launched.status, 202, "{}", launched.body);
    let id = launched.json()["id"].as_str().unwrap().to_string();
    let cancel = send(
        &server,
        "DELETE",
        &format!("/api/runs/{id}"),
        &[("Host", &own), ("Origin", "http://evil.example")],
        None,
    );
    assert_eq!(cancel.status, 403, "{}", cancel.body);
    assert_eq!(
        wait_final(&server, &own, &id)["status"],
        "succeeded",
        "the refused DELETE cancelled nothing"
    );
    // A page on an allowed host and port may.
    let allowed = send(
        &server,
        "POST",
        "/api/runs",
        &[("Host", &own), ("Origin", "https://lab.example:7000")],
        Some(&short_run()),
    );
    assert_eq!(allowed.status, 202, "{}", allowed.body);

    // A browser's preflight gets no CORS answer, so a cross-site fetch with JSON never starts.
    let preflight = send(
        &server,
        "OPTIONS",
        "/api/runs",
        &[
            ("Host", &own),
            ("Origin", "http://evil.example"),
            ("Access-Control-Request-Method", "POST"),
        ],
        None,
    );
    assert!(preflight.status >= 400, "{}", preflight.status);
    assert!(
        preflight
            .headers
            .iter()
            .all(|(n, _)| !n.starts_with("access-control-")),
        "{:?}",
        preflight.headers
    );
}

#[test]
fn the_page_and_every_answer_carry_the_security_headers() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("s.sqlite"), &[]);
    let own = format!("127.0.0.1:{}", server.addr.port());
    for path in [
        "/",
        "/index.html",
        "/app.js",
        "/style.css",
        "/api/runs",
        "/api/health",
        "/api/runs/nope",
    ] {
        let reply = send(&server, "GET", path, &[("Host", &own)], None);
        assert!(
            reply.status == 200 || reply.status == 404,
            "{path}: {}",
            reply.status
        );
        let csp = reply
            .header("content-security-policy")
            .unwrap_or_else(|| panic!("CSP on {path}"));
        for directive in [
            "default-src 'none'",
            "script-src 'self'",
            "style-src 'self'",
            "connect-src 'self'",
            "frame-ancestors 'none'",
        ] {
            assert!(csp.contains(directive), "{path}: {directive} in {csp}");
        }
        assert!(
            !csp.contains("unsafe-inline") && !csp.contains("unsafe-eval"),
            "{csp}"
        );
        assert_eq!(
            reply.header("x-content-type-options"),
            Some("nosniff"),
            "{path}"
        );
        assert_eq!(reply.header("x-frame-options"), Some("DENY"), "{path}");
        assert_eq!(
            reply.header("referrer-policy"),
            Some("no-referrer"),
            "{path}"
        );
        assert_eq!(reply.header("access-control-allow-origin"), None, "{path}");
    }
    // The page needs nothing the policy forbids: no inline script, handler or style.
    let page = send(&server, "GET", "/", &[("Host", &own)], None).body;
    assert!(
        !page.contains("<script>") && !page.contains("<style"),
        "inline code in the page"
    );
    assert!(
        !page.contains(" onsubmit=") && !page.contains(" onclick=") && !page.contains(" style="),
        "inline handlers or styles in the page"
    );
    let refused = send(&server, "GET", "/", &[("Host", "evil.example")], None);
    assert_eq!(refused.status, 403);
    assert_eq!(refused.header("x-frame-options"), Some("DENY"));
}

#[test]
fn with_a_token_the_token_guards_and_foreign_pages_still_cannot_post() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("s.sqlite"), &["--token", "s3cret"]);
    let auth = ("Authorization", "Bearer s3cret");
    // Behind a proxy that keeps its own name: a token server answers any Host.
    let reply = send(
        &server,
        "GET",
        "/api/runs",
        &[("Host", "lab.example"), auth],
        None,
    );
    assert_eq!(reply.status, 200, "{}", reply.body);
    let reply = send(
        &server,
        "GET",
        "/api/runs",
        &[("Host", "lab.example"), ("Authorization", "Bearer s3cre")],
        None,
    );
    assert_eq!(reply.status, 401, "{}", reply.body);
    assert_eq!(reply.header("www-authenticate"), Some("Bearer"));
    let reply = send(
        &server,
        "POST",
        "/api/runs",
        &[
            ("Host", "lab.example"),
            ("Origin", "http://evil.example"),
            auth,
        ],
        Some(&short_run()),
    );
    assert_eq!(reply.status, 403, "{}", reply.body);
    assert_eq!(reply.json()["error"]["code"], "origin_not_allowed");
}

#[test]
fn a_malformed_allowed_host_is_a_usage_error() {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--allowed-host",
            "http://lab.example/",
        ])
        .env_remove("LCSIM_TOKEN")
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("--allowed-host"), "{stderr}");
}
