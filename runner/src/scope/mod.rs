//! The live scope and online tuning (`flexjoint-run --scope [ADDR:PORT]`), and the replay
//! of a recorded run (`flexjoint-run scope LOG.csv`): a page in the browser.
//!
//! - [`hook`]: the real-time thread's side, [`hook::ScopeHook`] (the loop's
//!   [`crate::runloop::PeriodHook`]): lock-free rings, nothing that blocks, locks or
//!   allocates;
//! - [`collector`]: the scope's own thread: batches for the page, the tuning log;
//! - [`server`]: the HTTP server (axum), the page's assets embedded, the live stream;
//! - [`security`]: the token, the `Host` / `Origin` checks, the rate limit;
//! - [`tune`]: `--tune NAME=LO..HI` and the checks of a requested value;
//! - [`shadow`]: the check instance, a second instance of the FMU that checks every
//!   requested value before it is queued to the loop;
//! - [`replay`]: a recorded run's min/max per column.
//!
//! See runner/README.md, "Live scope and tuning".

pub mod collector;
pub mod hook;
pub mod replay;
pub mod security;
pub mod server;
pub mod shadow;
pub mod tune;

use std::net::{SocketAddr, TcpListener};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use collector::{Collector, Info, RunState, Shared};
use hook::ScopeHook;
use security::Token;
use server::{Limits, Mode, Server};
use shadow::Shadow;
use tune::Tunable;

/// The address `--scope` listens on when none is named.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";

/// Parse a listen address: an IP address and a port (`127.0.0.1:8765`, `[::1]:0`).
/// The unspecified addresses (`0.0.0.0`, `::`) are refused (the `Host` check needs the
/// one address the page is reached at). `Ok((addr, Some(warning)))` for an address other
/// than the loopback.
pub fn parse_listen(s: &str) -> Result<(SocketAddr, Option<String>), String> {
    let addr: SocketAddr = s
        .trim()
        .parse()
        .map_err(|_| format!("scope address `{s}`: expected IP:PORT, e.g. 127.0.0.1:8765"))?;
    if addr.ip().is_unspecified() {
        return Err(format!(
            "scope address `{s}`: name the one address to listen on (not {}): the page checks that it is reached at that address",
            addr.ip()
        ));
    }
    let warning = (!addr.ip().is_loopback()).then(|| {
        format!(
            "warning: the scope listens on {addr}, not on the loopback: anyone who can reach that address and learns the URL's token can tune and stop the run (and move the motor)"
        )
    });
    Ok((addr, warning))
}

fn bind(addr: SocketAddr) -> Result<TcpListener, String> {
    TcpListener::bind(addr).map_err(|e| format!("the scope cannot listen on {addr}: {e}"))
}

/// What a live scope needs to know of the run.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Where to listen.
    pub listen: SocketAddr,
    /// The loop period (s).
    pub period: f64,
    /// The FMU's outputs ([`crate::controller::ControllerFmu::output_names`]).
    pub outputs: Vec<String>,
    /// What the page may tune.
    pub tunables: Vec<Tunable>,
    /// The FMU's `u_min`, `u_max` at start (A; NaN if it has none).
    pub u_limits: (f64, f64),
}

/// A live scope: the server and the scope thread.
#[derive(Debug)]
pub struct LiveScope {
    shared: Arc<Shared>,
    collector: Collector,
    server: Server,
}

/// Start the scope of a run: the rings (the loop's [`ScopeHook`]), the scope thread,
/// the tuning log `tune_log`, and the server.
pub fn start_live(
    opts: LiveOptions,
    shadow: Option<Shadow>,
    tune_log: &Path,
    limits: Limits,
) -> Result<(ScopeHook, LiveScope), String> {
    let listener = bind(opts.listen)?;
    let token = Token::random()?;
    let (hook, ends) = hook::channel(&opts.outputs, opts.period);
    let info = Info {
        period: opts.period,
        outputs: opts.outputs,
        tunables: opts.tunables,
        u_limits: opts.u_limits,
        events: Default::default(),
        run: RunState::default(),
    };
    let (shared, collector) = collector::start(ends, info, shadow, tune_log)?;
    let server = server::start(listener, token, Mode::Live(shared.clone()), limits)?;
    Ok((
        hook,
        LiveScope {
            shared,
            collector,
            server,
        },
    ))
}

impl LiveScope {
    /// The page's URL (with the token).
    pub fn url(&self) -> &str {
        self.server.url()
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.server.addr()
    }

    /// After the loop: the last samples and the stop (`stop_text`) to every open page
    /// (each stream gets up to one second to take it), then stop serving.
    pub fn finish(self, stop_text: &str) {
        self.collector.finish(stop_text);
        let t = Instant::now();
        while self.shared.streams_ended.load(Ordering::SeqCst)
            < self.shared.streams.load(Ordering::SeqCst)
            && t.elapsed() < Duration::from_secs(1)
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.server.shutdown();
    }
}

/// Serve the recorded run `log` on `listen`: the server (until dropped) and the rows read.
pub fn serve_replay(log: &Path, listen: SocketAddr) -> Result<(Server, usize), String> {
    let r = replay::Replay::load(log)?;
    let rows = r.rows();
    let listener = bind(listen)?;
    let server = server::start(
        listener,
        Token::random()?,
        Mode::Replay(Arc::new(r)),
        Limits::default(),
    )?;
    Ok((server, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_addresses() {
        let (a, w) = parse_listen("127.0.0.1:8765").unwrap();
        assert_eq!(a.port(), 8765);
        assert!(w.is_none());
        assert!(parse_listen("[::1]:0").unwrap().1.is_none());
        let (_, w) = parse_listen("192.168.1.5:8765").unwrap();
        assert!(w.unwrap().contains("not on the loopback"));
        for bad in ["0.0.0.0:8765", "[::]:8765"] {
            assert!(
                parse_listen(bad)
                    .unwrap_err()
                    .contains("name the one address"),
                "{bad}"
            );
        }
        for bad in ["localhost:8765", "127.0.0.1", "8765", ""] {
            assert!(parse_listen(bad).is_err(), "{bad}");
        }
    }
}
