//! Who may talk to the scope (this page can move a motor): the access token (128 random
//! bits, compared in constant time), the `Host` header (against DNS rebinding), the
//! `Origin` / `Sec-Fetch-Site` headers (no other web page may read the stream, tune or
//! stop), and a token-bucket rate limit. Pure functions of the request's parts, so that
//! each refusal is tested without a network.

use std::net::SocketAddr;
use std::sync::Mutex;
use std::time::Instant;

/// Bytes of randomness in the token (128 bits).
pub const TOKEN_BYTES: usize = 16;

/// The longest request target accepted (path and query), bytes.
pub const MAX_URI: usize = 512;

/// The access token: [`TOKEN_BYTES`] random bytes as lowercase hex.
#[derive(Clone)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(..)")
    }
}

impl Token {
    /// A fresh token from the operating system's random source.
    pub fn random() -> Result<Token, String> {
        let mut b = [0u8; TOKEN_BYTES];
        getrandom::fill(&mut b).map_err(|e| format!("no random source for the token: {e}"))?;
        Ok(Token(b.iter().map(|x| format!("{x:02x}")).collect()))
    }

    /// The token as it appears in the URL.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is the token: compared in constant time (a wrong length is
    /// refused without comparing, which tells only the length, and that is public).
    pub fn matches(&self, given: &str) -> bool {
        constant_time_eq::constant_time_eq(self.0.as_bytes(), given.as_bytes())
    }
}

/// Why a request was refused (the HTTP status and a short reason for the body).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// HTTP status code.
    pub status: u16,
    /// Reason (plain text, no request data echoed).
    pub reason: &'static str,
}

const fn refuse(status: u16, reason: &'static str) -> Refusal {
    Refusal { status, reason }
}

/// The parts of a request the guard looks at.
#[derive(Debug, Clone, Copy)]
pub struct RequestParts<'a> {
    /// `GET`, `POST`, ...
    pub method: &'a str,
    /// The request target (path and query).
    pub uri: &'a str,
    /// The query string (without `?`), if any.
    pub query: Option<&'a str>,
    /// The `Host` header (absent: `None`; several: refused by the caller).
    pub host: Option<&'a str>,
    /// The `Origin` header.
    pub origin: Option<&'a str>,
    /// The `Sec-Fetch-Site` header.
    pub fetch_site: Option<&'a str>,
    /// The request is the live stream (checked like a state-changing request).
    pub is_stream: bool,
}

/// The token value of a query string (`token=...`), if there is exactly one.
pub fn query_token(query: Option<&str>) -> Option<&str> {
    let mut found = None;
    for kv in query?.split('&') {
        if let Some(v) = kv.strip_prefix("token=") {
            if found.is_some() {
                return None;
            }
            found = Some(v);
        }
    }
    found
}

/// The checks of every request, in order: size of the target, method, `Host`, the
/// token, then (for state-changing requests and the stream) `Origin` and
/// `Sec-Fetch-Site`.
#[derive(Debug)]
pub struct Guard {
    token: Token,
    /// `IP:PORT` as the URL names it (`[::1]:PORT` for IPv6).
    host: String,
    /// `http://IP:PORT`.
    origin: String,
}

impl Guard {
    /// The guard of a server listening on `addr` with `token`.
    pub fn new(addr: SocketAddr, token: Token) -> Guard {
        let host = addr.to_string();
        Guard {
            token,
            origin: format!("http://{host}"),
            host,
        }
    }

    /// The URL of the page (the one printed at start).
    pub fn url(&self) -> String {
        format!("{}/?token={}", self.origin, self.token.as_str())
    }

    /// The token (for the page's own links).
    pub fn token(&self) -> &Token {
        &self.token
    }

    /// Accept or refuse a request (refusals tested one by one in this module).
    pub fn check(&self, r: &RequestParts) -> Result<(), Refusal> {
        if r.uri.len() > MAX_URI {
            return Err(refuse(414, "request target too long"));
        }
        let changes_state = match r.method {
            "GET" | "HEAD" => false,
            "POST" => true,
            // no CORS: a preflight (OPTIONS) gets no Access-Control-* answer
            _ => return Err(refuse(405, "method not allowed")),
        };
        match r.host {
            Some(h) if h == self.host => {}
            Some(_) => return Err(refuse(421, "wrong Host header (not the scope's address)")),
            None => return Err(refuse(400, "no Host header")),
        }
        match query_token(r.query) {
            Some(t) if self.token.matches(t) => {}
            Some(_) => return Err(refuse(403, "wrong token")),
            None => return Err(refuse(401, "no token (open the URL the runner printed)")),
        }
        if let Some(site) = r.fetch_site {
            // a browser says where the request comes from; only the page itself (and the
            // address typed or pasted: `none`, for the page's own navigation) may come in
            let ok = site == "same-origin" || (site == "none" && !changes_state && !r.is_stream);
            if !ok {
                return Err(refuse(403, "cross-site request"));
            }
        }
        if changes_state || r.is_stream {
            match r.origin {
                Some(o) if o == self.origin => {}
                Some(_) => return Err(refuse(403, "wrong Origin")),
                // browsers send Origin on every POST; a same-origin stream may omit it
                None if changes_state => return Err(refuse(403, "no Origin header")),
                None => {}
            }
        }
        Ok(())
    }
}

/// A token bucket: `burst` requests at once, refilled at `per_second`.
#[derive(Debug)]
pub struct RateLimit {
    state: Mutex<(f64, Instant)>,
    burst: f64,
    per_second: f64,
}

impl RateLimit {
    /// A full bucket.
    pub fn new(burst: u32, per_second: f64) -> RateLimit {
        RateLimit {
            state: Mutex::new((f64::from(burst), Instant::now())),
            burst: f64::from(burst),
            per_second,
        }
    }

    /// Take one request from the bucket; `false` = over the limit.
    pub fn allow(&self) -> bool {
        let Ok(mut s) = self.state.lock() else {
            return false;
        };
        let now = Instant::now();
        let refill = now.duration_since(s.1).as_secs_f64() * self.per_second;
        s.0 = (s.0 + refill).min(self.burst);
        s.1 = now;
        if s.0 >= 1.0 {
            s.0 -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> (Guard, String) {
        let t = Token::random().unwrap();
        let s = t.as_str().to_string();
        (Guard::new("127.0.0.1:8123".parse().unwrap(), t), s)
    }

    fn get<'a>(query: &'a str) -> RequestParts<'a> {
        RequestParts {
            method: "GET",
            uri: "/",
            query: Some(query),
            host: Some("127.0.0.1:8123"),
            origin: None,
            fetch_site: None,
            is_stream: false,
        }
    }

    #[test]
    fn token_is_128_random_bits_in_hex() {
        let a = Token::random().unwrap();
        let b = Token::random().unwrap();
        assert_eq!(a.as_str().len(), 2 * TOKEN_BYTES);
        assert!(a.as_str().bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a.as_str(), b.as_str());
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(&a.as_str()[1..]));
        assert!(!a.matches(""));
        assert!(
            !format!("{a:?}").contains(a.as_str()),
            "Debug leaks the token"
        );
    }

    #[test]
    fn the_right_request_passes() {
        let (g, t) = guard();
        let q = format!("token={t}");
        assert_eq!(g.check(&get(&q)), Ok(()));
        assert_eq!(g.url(), format!("http://127.0.0.1:8123/?token={t}"));
        let post = RequestParts {
            method: "POST",
            origin: Some("http://127.0.0.1:8123"),
            fetch_site: Some("same-origin"),
            ..get(&q)
        };
        assert_eq!(g.check(&post), Ok(()));
    }

    #[test]
    fn refusals() {
        let (g, t) = guard();
        let q = format!("token={t}");
        let status = |r: &RequestParts| g.check(r).map_err(|e| e.status);
        // no token, a wrong one, two of them, a prefix of the right one
        assert_eq!(status(&get("")), Err(401));
        assert_eq!(
            status(&RequestParts {
                query: None,
                ..get("")
            }),
            Err(401)
        );
        assert_eq!(
            status(&get("token=00112233445566778899aabbccddeeff")),
            Err(403)
        );
        assert_eq!(status(&get(&format!("{q}&{q}"))), Err(401));
        assert_eq!(status(&get(&format!("token={}", &t[..31]))), Err(403));
        // DNS rebinding: the right token under another name
        for host in [
            "evil.example:8123",
            "localhost:8123",
            "127.0.0.1:8124",
            "127.0.0.1",
        ] {
            let r = RequestParts {
                host: Some(host),
                ..get(&q)
            };
            assert_eq!(status(&r), Err(421), "{host}");
        }
        assert_eq!(
            status(&RequestParts {
                host: None,
                ..get(&q)
            }),
            Err(400)
        );
        // a state-changing request without or with another Origin
        let post = RequestParts {
            method: "POST",
            ..get(&q)
        };
        assert_eq!(status(&post), Err(403));
        for o in [
            "http://evil.example",
            "null",
            "http://127.0.0.1:8124",
            "https://127.0.0.1:8123",
        ] {
            assert_eq!(
                status(&RequestParts {
                    origin: Some(o),
                    ..post
                }),
                Err(403),
                "{o}"
            );
        }
        // the stream: another Origin, or a cross-site fetch
        let stream = RequestParts {
            is_stream: true,
            ..get(&q)
        };
        assert_eq!(status(&stream), Ok(()));
        let evil = Some("http://evil.example");
        assert_eq!(
            status(&RequestParts {
                origin: evil,
                ..stream
            }),
            Err(403)
        );
        for site in ["cross-site", "same-site", "none"] {
            let r = RequestParts {
                fetch_site: Some(site),
                ..stream
            };
            assert_eq!(status(&r), Err(403), "{site}");
        }
        // other methods (a CORS preflight included), an oversized target
        for m in ["OPTIONS", "PUT", "DELETE", "TRACE"] {
            assert_eq!(
                status(&RequestParts {
                    method: m,
                    ..get(&q)
                }),
                Err(405),
                "{m}"
            );
        }
        let long = "x".repeat(MAX_URI + 1);
        assert_eq!(
            status(&RequestParts {
                uri: &long,
                ..get(&q)
            }),
            Err(414)
        );
    }

    #[test]
    fn rate_limit_refuses_past_the_burst() {
        // a refill slower than any test takes: the count does not depend on timing
        let r = RateLimit::new(3, 1e-9);
        assert!(r.allow() && r.allow() && r.allow());
        assert!(!r.allow());
        assert!(!r.allow());
    }
}
