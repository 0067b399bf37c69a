//! The scope's HTTP server (axum on a one-thread tokio runtime, in its own thread; std
//! networking, nothing platform-specific): the page and its assets (embedded in the
//! binary), the state, the live stream (server-sent events), tuning and the stop
//! button (live runs), the min/max ranges of a recorded run (replay).
//!
//! Every request goes through `secure` first: the checks of
//! [`super::security::Guard`] (token, `Host`, `Origin`), then the rate limit. No CORS
//! header is ever sent; the page may not be framed; nothing is cached.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};
use tokio::sync::broadcast::error::RecvError;

use super::collector::{Event, Shared};
use super::replay::Replay;
use super::security::{Guard, RateLimit, RequestParts, Token};
use super::tune::check_request;

/// The page (the token is filled in where it says `{{TOKEN}}`).
const INDEX_HTML: &str = include_str!("assets/index.html");
/// The page's script: the plots (min/max per pixel column), tuning, stop, replay.
const APP_JS: &str = include_str!("assets/app.js");
/// The page's style.
const STYLE_CSS: &str = include_str!("assets/style.css");

/// The largest request body accepted (bytes): a tuning request is ~40.
pub const MAX_BODY: usize = 1024;

/// What the server serves.
#[derive(Debug, Clone)]
pub enum Mode {
    /// A run in progress.
    Live(Arc<Shared>),
    /// A recorded run.
    Replay(Arc<Replay>),
}

/// The server's limits.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Requests at once (any kind), then ...
    pub burst: u32,
    /// ... this many a second.
    pub per_second: f64,
    /// Tuning requests at once, then ...
    pub tune_burst: u32,
    /// ... this many a second.
    pub tune_per_second: f64,
    /// Live streams open at once.
    pub max_streams: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            burst: 200,
            per_second: 50.0,
            tune_burst: 10,
            tune_per_second: 5.0,
            max_streams: 16,
        }
    }
}

struct App {
    guard: Guard,
    rate: RateLimit,
    tune_rate: RateLimit,
    limits: Limits,
    mode: Mode,
}

/// A running server.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    url: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    handle: Option<JoinHandle<()>>,
}

impl Server {
    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's URL, with the token.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Stop serving (open connections get one second to finish) and join the thread.
    pub fn shutdown(mut self) {
        self.stop_and_join();
    }

    fn stop_and_join(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}

/// Serve `mode` on `listener` (bound by the caller, so that a bad address fails
/// before anything starts) with `token`.
pub fn start(
    listener: std::net::TcpListener,
    token: Token,
    mode: Mode,
    limits: Limits,
) -> Result<Server, String> {
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    listener
        .set_nonblocking(true)
        .map_err(|e| format!("scope listener: {e}"))?;
    let guard = Guard::new(addr, token);
    let url = guard.url();
    let app = Arc::new(App {
        guard,
        rate: RateLimit::new(limits.burst, limits.per_second),
        tune_rate: RateLimit::new(limits.tune_burst, limits.tune_per_second),
        limits,
        mode,
    });
    let router = Router::new()
        .route("/", get(index))
        .route("/app.js", get(app_js))
        .route("/style.css", get(style_css))
        .route("/api/state", get(state))
        .route("/api/stream", get(stream))
        .route("/api/range", get(range))
        .route("/api/tune", post(tune))
        .route("/api/stop", post(stop))
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .layer(middleware::from_fn_with_state(app.clone(), secure))
        .with_state(app);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .map_err(|e| format!("scope server runtime: {e}"))?;
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let handle = std::thread::Builder::new()
        .name("flexjoint-scope-http".into())
        .spawn(move || {
            rt.block_on(async move {
                let listener = match tokio::net::TcpListener::from_std(listener) {
                    Ok(l) => l,
                    Err(e) => {
                        crate::out::err(format_args!("flexjoint-run: scope server: {e}"));
                        return;
                    }
                };
                let (gtx, grx) = tokio::sync::oneshot::channel::<()>();
                let task = tokio::spawn(async move {
                    axum::serve(listener, router)
                        .with_graceful_shutdown(async {
                            let _ = grx.await;
                        })
                        .await
                });
                let _ = stop_rx.await;
                let _ = gtx.send(());
                let _ = tokio::time::timeout(Duration::from_secs(1), task).await;
            });
            rt.shutdown_timeout(Duration::from_millis(100));
        })
        .map_err(|e| format!("cannot start the scope server thread: {e}"))?;
    Ok(Server {
        addr,
        url,
        stop: Some(stop_tx),
        handle: Some(handle),
    })
}

/// A plain-text answer.
fn text(status: u16, body: impl Into<String>) -> Response {
    let code = StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    (
        code,
        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
        body.into(),
    )
        .into_response()
}

/// A JSON answer.
fn json_response(status: StatusCode, v: &Value) -> Response {
    (
        status,
        [(header::CONTENT_TYPE, "application/json")],
        v.to_string(),
    )
        .into_response()
}

/// One header's value as text; `Err` if it is there more than once or not UTF-8.
fn one_header(h: &HeaderMap, name: header::HeaderName) -> Result<Option<&str>, ()> {
    let mut it = h.get_all(name).iter();
    match (it.next(), it.next()) {
        (None, _) => Ok(None),
        (Some(v), None) => v.to_str().map(Some).map_err(|_| ()),
        (Some(_), Some(_)) => Err(()),
    }
}

/// Every request: the security checks, the rate limit, then the handler; the
/// response gets the headers that keep it out of caches, frames and other origins.
async fn secure(State(app): State<Arc<App>>, req: Request, next: Next) -> Response {
    let mut resp = match check(&app, &req) {
        Ok(()) => next.run(req).await,
        Err(r) => r,
    };
    let h = resp.headers_mut();
    let set = |h: &mut HeaderMap, k: header::HeaderName, v: &'static str| {
        h.insert(k, HeaderValue::from_static(v));
    };
    set(h, header::CACHE_CONTROL, "no-store");
    set(h, header::X_CONTENT_TYPE_OPTIONS, "nosniff");
    set(h, header::REFERRER_POLICY, "no-referrer");
    set(h, header::X_FRAME_OPTIONS, "DENY");
    set(
        h,
        header::CONTENT_SECURITY_POLICY,
        "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; img-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
    );
    resp
}

fn check(app: &App, req: &Request) -> Result<(), Response> {
    let h = req.headers();
    let bad = |what: &str| {
        text(
            400,
            format!("{what} header given more than once or not text"),
        )
    };
    let host = one_header(h, header::HOST).map_err(|()| bad("Host"))?;
    let origin = one_header(h, header::ORIGIN).map_err(|()| bad("Origin"))?;
    let fetch_site = one_header(h, header::HeaderName::from_static("sec-fetch-site"))
        .map_err(|()| bad("Sec-Fetch-Site"))?;
    let uri = req.uri();
    let parts = RequestParts {
        method: req.method().as_str(),
        uri: uri.path_and_query().map_or("", |p| p.as_str()),
        query: uri.query(),
        host,
        origin,
        fetch_site,
        is_stream: uri.path() == "/api/stream",
    };
    app.guard
        .check(&parts)
        .map_err(|r| text(r.status, r.reason))?;
    if !app.rate.allow() {
        return Err(text(429, "too many requests"));
    }
    Ok(())
}

async fn not_found() -> Response {
    text(404, "not found")
}

async fn index(State(app): State<Arc<App>>) -> Response {
    let html = INDEX_HTML.replace("{{TOKEN}}", app.guard.token().as_str());
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response()
}

async fn app_js() -> Response {
    (
        [(header::CONTENT_TYPE, "text/javascript; charset=utf-8")],
        APP_JS,
    )
        .into_response()
}

async fn style_css() -> Response {
    (
        [(header::CONTENT_TYPE, "text/css; charset=utf-8")],
        STYLE_CSS,
    )
        .into_response()
}

async fn state(State(app): State<Arc<App>>) -> Response {
    let v = match &app.mode {
        Mode::Live(s) => s.info.lock().unwrap_or_else(|e| e.into_inner()).to_json(),
        Mode::Replay(r) => r.info_json(),
    };
    json_response(StatusCode::OK, &v)
}

/// Counts an open stream; the count goes down when the stream is dropped.
struct StreamSlot(Arc<Shared>);

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.0.streams.fetch_sub(1, Ordering::SeqCst);
    }
}

struct StreamState {
    initial: VecDeque<Event>,
    rx: tokio::sync::broadcast::Receiver<Event>,
    slot: StreamSlot,
    done: bool,
}

async fn stream(State(app): State<Arc<App>>) -> Response {
    let Mode::Live(shared) = &app.mode else {
        return text(404, "a replay has no live stream");
    };
    let n = shared.streams.fetch_add(1, Ordering::SeqCst);
    let slot = StreamSlot(shared.clone());
    if n >= app.limits.max_streams {
        return text(503, "too many open streams");
    }
    // subscribe first, then take the recent batches: a batch may come twice (the page
    // drops samples it has), none is missed
    let rx = shared.events.subscribe();
    let mut initial: VecDeque<Event> = VecDeque::new();
    let hello = shared
        .info
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .to_json();
    initial.push_back(("hello", hello.to_string().into()));
    for (_, b) in shared
        .recent
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
    {
        initial.push_back(("data", b.clone()));
    }
    let ended = shared.ended.load(Ordering::SeqCst);
    let st = StreamState {
        initial,
        rx,
        slot,
        done: false,
    };
    let events = futures_util::stream::unfold(st, move |mut st| async move {
        if st.done {
            return None;
        }
        if let Some((name, data)) = st.initial.pop_front() {
            if st.initial.is_empty() && ended {
                st.done = true;
                st.slot.0.streams_ended.fetch_add(1, Ordering::SeqCst);
            }
            return Some((
                Ok::<_, Infallible>(SseEvent::default().event(name).data(&*data)),
                st,
            ));
        }
        match st.rx.recv().await {
            Ok((name, data)) => {
                if name == "end" {
                    st.done = true;
                    st.slot.0.streams_ended.fetch_add(1, Ordering::SeqCst);
                }
                Some((Ok(SseEvent::default().event(name).data(&*data)), st))
            }
            // a stream that fell behind: say how many events it lost, go on
            Err(RecvError::Lagged(n)) => Some((
                Ok(SseEvent::default().event("lagged").data(n.to_string())),
                st,
            )),
            Err(RecvError::Closed) => None,
        }
    });
    Sse::new(events)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
        .into_response()
}

async fn tune(State(app): State<Arc<App>>, body: Bytes) -> Response {
    let Mode::Live(shared) = &app.mode else {
        return text(404, "a replay cannot be tuned");
    };
    if !app.tune_rate.allow() {
        return text(429, "too many tuning requests");
    }
    let v: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(_) => return text(400, "expected {\"name\": NAME, \"value\": NUMBER}"),
    };
    let (Some(name), Some(value)) = (v["name"].as_str(), v["value"].as_f64()) else {
        return text(400, "expected {\"name\": NAME, \"value\": NUMBER}");
    };
    if shared.ended.load(Ordering::SeqCst) {
        return text(409, "the run has ended");
    }
    let (index, vr) = {
        let info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
        match check_request(&info.tunables, name, value) {
            Ok(i) => (i, info.tunables[i].vr),
            Err(e) => {
                let status = match e {
                    super::tune::TuneRefusal::NotTunable => StatusCode::FORBIDDEN,
                    _ => StatusCode::UNPROCESSABLE_ENTITY,
                };
                return json_response(
                    status,
                    &json!({"status": "refused", "name": name, "value": value, "reason": e.to_string()}),
                );
            }
        }
    };
    let id = shared.next_id.fetch_add(1, Ordering::SeqCst);
    let mut req = super::hook::TuneRequest {
        id,
        index,
        vr,
        value,
        previous: f64::NAN,
    };
    // the FMU's own check, on the check instance (its own thread: a `k` designs the
    // controller again), before anything is queued to the loop; one request at a time
    // from the check to the queue, so the loop gets them in the order they were checked
    let _order = shared.tune_order.lock().await;
    if shared.shadow.is_some() {
        let (sh, n) = (shared.clone(), name.to_string());
        let checked = tokio::task::spawn_blocking(move || {
            sh.shadow
                .as_ref()
                .map_or(Ok(f64::NAN), |s| s.check(&n, vr, value))
        })
        .await
        .unwrap_or_else(|_| Err("the tuning check failed".into()));
        match checked {
            Ok(previous) => req.previous = previous,
            Err(reason) => {
                let k = shared.info.lock().unwrap_or_else(|e| e.into_inner()).run.k;
                shared
                    .refusals
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(super::hook::TuneOutcome {
                        request: req,
                        k,
                        result: Err(reason.clone().into()),
                        apply_ns: None,
                    });
                return json_response(
                    StatusCode::UNPROCESSABLE_ENTITY,
                    &json!({"status": "refused", "id": id, "name": name, "value": value,
                        "reason": format!("refused by the FMU: {reason}; nothing changed")}),
                );
            }
        }
    }
    let pushed = shared
        .requests
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(req)
        .is_ok();
    if !pushed {
        if let Some(sh) = &shared.shadow {
            // accepted there, but it will not reach the loop
            sh.restore(vr, req.previous);
        }
        return json_response(
            StatusCode::SERVICE_UNAVAILABLE,
            &json!({"status": "refused", "name": name, "value": value, "reason": "the tuning queue is full; try again"}),
        );
    }
    json_response(
        StatusCode::ACCEPTED,
        &json!({"status": "queued", "id": id, "name": name, "value": value}),
    )
}

async fn stop(State(app): State<Arc<App>>) -> Response {
    let Mode::Live(shared) = &app.mode else {
        return text(404, "a replay has no run to stop");
    };
    shared.stop.store(true, Ordering::SeqCst);
    json_response(StatusCode::ACCEPTED, &json!({"status": "stopping"}))
}

async fn range(State(app): State<Arc<App>>, req: Request<Body>) -> Response {
    let Mode::Replay(r) = &app.mode else {
        return text(404, "a live run has no recorded range");
    };
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    let mut n = 1000usize;
    for kv in req.uri().query().unwrap_or("").split('&') {
        let Some((k, v)) = kv.split_once('=') else {
            continue;
        };
        match k {
            "t0" => t0 = v.parse().unwrap_or(t0),
            "t1" => t1 = v.parse().unwrap_or(t1),
            "n" => n = v.parse().unwrap_or(n),
            _ => {}
        }
    }
    if n == 0 || n > 8192 {
        return text(400, "n must be 1..=8192 columns");
    }
    json_response(StatusCode::OK, &r.range_json(t0, t1, n))
}

#[cfg(test)]
mod tests {
    //! The refusals over real HTTP (the guard's own checks are tested one by one in
    //! `security`): each answered with its status, none with a CORS header, and none
    //! changing the state.
    use super::*;
    use crate::scope::collector::{self, Info, RunState};
    use crate::scope::hook::{self, TUNE_QUEUE};
    use crate::scope::tune::Tunable;
    use std::io::{Read, Write};
    use std::net::TcpStream;

    struct Fixture {
        server: Server,
        shared: Arc<Shared>,
        token: String,
        host: String,
        _hook: hook::ScopeHook,
        _collector: collector::Collector,
        dir: std::path::PathBuf,
    }

    fn fixture(name: &str, limits: Limits) -> Fixture {
        let dir = std::env::temp_dir().join(format!("fjr-scope-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let outputs: Vec<String> = ["u", "y_m", "x_hat[1]", "sigma"].map(String::from).to_vec();
        let (hook, ends) = hook::channel(&outputs, 1e-3);
        let info = Info {
            period: 1e-3,
            outputs,
            tunables: vec![Tunable {
                name: "k".into(),
                vr: 61,
                lo: 1.0,
                hi: 50.0,
                value: 10.0,
            }],
            u_limits: (-0.94, 0.94),
            events: Default::default(),
            run: RunState::default(),
        };
        let (shared, collector) =
            collector::start(ends, info, None, &dir.join("t.tune.csv")).unwrap();
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let token = Token::random().unwrap();
        let t = token.as_str().to_string();
        let server = start(listener, token, Mode::Live(shared.clone()), limits).unwrap();
        let host = server.addr().to_string();
        Fixture {
            server,
            shared,
            token: t,
            host,
            _hook: hook,
            _collector: collector,
            dir,
        }
    }

    impl Drop for Fixture {
        fn drop(&mut self) {
            std::fs::remove_dir_all(&self.dir).ok();
        }
    }

    /// One request (`Connection: close`); the status and the whole response.
    fn request(f: &Fixture, head: &str, body: &str) -> (u16, String) {
        let mut s = TcpStream::connect(f.server.addr()).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let req = format!(
            "{head}\r\nConnection: close\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        );
        s.write_all(req.as_bytes()).unwrap();
        let mut out = String::new();
        let _ = s.read_to_string(&mut out);
        let status = out
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or(0);
        (status, out)
    }

    fn post(f: &Fixture, path: &str, body: &str) -> (u16, String) {
        request(
            f,
            &format!(
                "POST {path}?token={} HTTP/1.1\r\nHost: {}\r\nOrigin: http://{}\r\nContent-Type: application/json",
                f.token, f.host, f.host
            ),
            body,
        )
    }

    fn lenient() -> Limits {
        Limits {
            tune_burst: 1000,
            ..Limits::default()
        }
    }

    #[test]
    fn the_page_and_its_assets_with_the_token() {
        let f = fixture("page", lenient());
        let (s, r) = request(
            &f,
            &format!("GET /?token={} HTTP/1.1\r\nHost: {}", f.token, f.host),
            "",
        );
        assert_eq!(s, 200, "{r}");
        assert!(r.contains(&format!("app.js?token={}", f.token)));
        assert!(r.contains("frame-ancestors 'none'"), "{r}");
        assert!(!r.to_ascii_lowercase().contains("access-control-"), "{r}");
        for p in ["/app.js", "/style.css", "/api/state"] {
            let (s, r) = request(
                &f,
                &format!("GET {p}?token={} HTTP/1.1\r\nHost: {}", f.token, f.host),
                "",
            );
            assert_eq!(s, 200, "{p}: {r}");
        }
    }

    #[test]
    fn refusals_over_http() {
        let f = fixture("refusals", lenient());
        let (t, h) = (&f.token, &f.host);
        let get = |head: String| request(&f, &head, "").0;
        // no token, a wrong token, another Host, a cross-site fetch, OPTIONS (no CORS)
        assert_eq!(get(format!("GET / HTTP/1.1\r\nHost: {h}")), 401);
        assert_eq!(
            get(format!(
                "GET /api/state?token={} HTTP/1.1\r\nHost: {h}",
                "f".repeat(32)
            )),
            403
        );
        assert_eq!(
            get(format!(
                "GET /?token={t} HTTP/1.1\r\nHost: attacker.example:80"
            )),
            421
        );
        assert_eq!(
            get(format!(
                "GET /?token={t} HTTP/1.1\r\nHost: {h}\r\nHost: {h}"
            )),
            400
        );
        assert_eq!(get(format!("GET /?token={t} HTTP/1.1")), 400);
        assert_eq!(
            get(format!(
                "GET /api/state?token={t} HTTP/1.1\r\nHost: {h}\r\nSec-Fetch-Site: cross-site"
            )),
            403
        );
        let (s, r) = request(
            &f,
            &format!(
                "OPTIONS /api/tune?token={t} HTTP/1.1\r\nHost: {h}\r\nOrigin: http://evil.example\r\nAccess-Control-Request-Method: POST"
            ),
            "",
        );
        assert_eq!(s, 405);
        assert!(!r.to_ascii_lowercase().contains("access-control-"), "{r}");
        // the stream from another origin
        assert_eq!(
            get(format!(
                "GET /api/stream?token={t} HTTP/1.1\r\nHost: {h}\r\nOrigin: http://evil.example"
            )),
            403
        );
        // state-changing requests without / with another Origin: nothing stopped
        for origin in ["", "\r\nOrigin: http://evil.example", "\r\nOrigin: null"] {
            let head = format!("POST /api/stop?token={t} HTTP/1.1\r\nHost: {h}{origin}");
            assert_eq!(request(&f, &head, "").0, 403, "{origin:?}");
        }
        assert!(!f.shared.stop.load(Ordering::SeqCst));
        // an oversized target, an oversized body, a malformed body
        assert_eq!(
            get(format!(
                "GET /?token={t}&x={} HTTP/1.1\r\nHost: {h}",
                "a".repeat(600)
            )),
            414
        );
        let big = format!(
            "{{\"name\":\"k\",\"value\":20,\"pad\":\"{}\"}}",
            "x".repeat(MAX_BODY)
        );
        assert_eq!(post(&f, "/api/tune", &big).0, 413);
        assert_eq!(post(&f, "/api/tune", "k=20").0, 400);
        assert_eq!(post(&f, "/api/tune", "{\"name\":\"k\"}").0, 400);
        // undeclared tunables, values out of the limits or not finite
        let (s, r) = post(
            &f,
            "/api/tune",
            "{\"name\":\"observer_bandwidth\",\"value\":30}",
        );
        assert_eq!(s, 403, "{r}");
        assert_eq!(
            post(&f, "/api/tune", "{\"name\":\"k\",\"value\":50.5}").0,
            422
        );
        assert_eq!(post(&f, "/api/tune", "{\"name\":\"k\",\"value\":0}").0, 422);
        assert_eq!(
            post(&f, "/api/tune", "{\"name\":\"k\",\"value\":1e999}").0,
            400
        );
        // nothing was queued by any of these
        assert_eq!(f.shared.next_id.load(Ordering::SeqCst), 1);
        // a live run has no replay range
        assert_eq!(
            get(format!("GET /api/range?token={t} HTTP/1.1\r\nHost: {h}")),
            404
        );
        // the accepted ones: queued until the queue is full, then refused
        for i in 0..TUNE_QUEUE {
            let (s, r) = post(&f, "/api/tune", "{\"name\":\"k\",\"value\":20}");
            assert_eq!(s, 202, "{i}: {r}");
        }
        let (s, r) = post(&f, "/api/tune", "{\"name\":\"k\",\"value\":20}");
        assert_eq!(s, 503, "{r}");
        assert!(r.contains("queue is full"));
        // the stop button
        assert_eq!(post(&f, "/api/stop", "").0, 202);
        assert!(f.shared.stop.load(Ordering::SeqCst));
        // after the end of the run: no tuning
        f.shared.ended.store(true, Ordering::SeqCst);
        assert_eq!(
            post(&f, "/api/tune", "{\"name\":\"k\",\"value\":20}").0,
            409
        );
    }

    #[test]
    fn rate_limits() {
        let f = fixture(
            "rate",
            Limits {
                burst: 5,
                per_second: 1e-9,
                ..Limits::default()
            },
        );
        let head = format!(
            "GET /api/state?token={} HTTP/1.1\r\nHost: {}",
            f.token, f.host
        );
        let codes: Vec<u16> = (0..7).map(|_| request(&f, &head, "").0).collect();
        assert_eq!(codes, [200, 200, 200, 200, 200, 429, 429]);
        let g = fixture(
            "tune-rate",
            Limits {
                tune_burst: 2,
                tune_per_second: 1e-9,
                ..Limits::default()
            },
        );
        let codes: Vec<u16> = (0..3)
            .map(|_| post(&g, "/api/tune", "{\"name\":\"k\",\"value\":20}").0)
            .collect();
        assert_eq!(codes, [202, 202, 429]);
    }

    #[test]
    fn too_many_streams() {
        let f = fixture(
            "streams",
            Limits {
                max_streams: 2,
                ..Limits::default()
            },
        );
        let head = format!(
            "GET /api/stream?token={} HTTP/1.1\r\nHost: {}\r\n\r\n",
            f.token, f.host
        );
        let open = |f: &Fixture| {
            let mut s = TcpStream::connect(f.server.addr()).unwrap();
            s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
            s.write_all(head.as_bytes()).unwrap();
            let mut buf = [0u8; 4096];
            let n = s.read(&mut buf).unwrap();
            (s, String::from_utf8_lossy(&buf[..n]).into_owned())
        };
        let (_a, ra) = open(&f);
        assert!(ra.starts_with("HTTP/1.1 200"), "{ra}");
        assert!(ra.contains("text/event-stream"), "{ra}");
        let (_b, rb) = open(&f);
        assert!(rb.starts_with("HTTP/1.1 200"), "{rb}");
        let (_c, rc) = open(&f);
        assert!(rc.starts_with("HTTP/1.1 503"), "{rc}");
    }
}
