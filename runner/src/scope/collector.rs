//! The scope's own thread (normal priority): it polls the rings of [`super::hook`]
//! every 20 ms (the loop never wakes it), batches the samples into the page's JSON
//! events, keeps the last window of them for a tab that connects, hands the tuning
//! outcomes to the page and to the tuning log (`LOG.tune.csv`), and broadcasts to every
//! open stream. A stream that does not keep up loses batches (bounded broadcast
//! queue), never the loop's time: memory stays bounded however long the run.

use std::collections::VecDeque;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::sync::broadcast;

use super::hook::{Sample, ScopeEnds, TuneOutcome, TuneRequest};
use super::shadow::Shadow;
use super::tune::Tunable;

/// Seconds of samples a tab that connects gets at once (the page's rolling window).
pub const WINDOW_S: f64 = 10.0;

/// Events the broadcast queue holds for a slow stream (about 5 s of batches).
pub const BROADCAST_EVENTS: usize = 256;

/// Tuning events the page is shown (the log file has all of them).
pub const MAX_EVENTS: usize = 200;

/// One event of the stream: its SSE event name and JSON data.
pub type Event = (&'static str, Arc<str>);

/// What the page's state shows of the run.
#[derive(Debug, Clone, Default)]
pub struct RunState {
    /// The last sample's index.
    pub k: u64,
    /// RMS of `y - y_m` so far (rad).
    pub rms: f64,
    /// Overruns so far.
    pub overruns: u64,
    /// Periods skipped so far (after stalls).
    pub skipped: u64,
    /// Samples the scope ring dropped.
    pub dropped: u64,
    /// Set when the run has stopped: how it stopped.
    pub stopped: Option<String>,
}

/// The state the page is given when it connects (and that the server updates).
#[derive(Debug)]
pub struct Info {
    /// The loop period (s).
    pub period: f64,
    /// The names of the FMU outputs the run has.
    pub outputs: Vec<String>,
    /// The run's tunables (their values in force).
    pub tunables: Vec<Tunable>,
    /// The FMU's `u_min`, `u_max` in force (A), if it has them.
    pub u_limits: (f64, f64),
    /// The last [`MAX_EVENTS`] tuning events (JSON).
    pub events: VecDeque<Value>,
    /// The run so far.
    pub run: RunState,
}

impl Info {
    /// The state as the page reads it (`GET /api/state`, the stream's `hello`).
    pub fn to_json(&self) -> Value {
        json!({
            "mode": "live",
            "period": self.period,
            "window_s": WINDOW_S,
            "outputs": self.outputs,
            "u_limits": [self.u_limits.0, self.u_limits.1],
            "tunables": self.tunables.iter().map(|t| json!({
                "name": t.name, "lo": t.lo, "hi": t.hi, "value": t.value,
            })).collect::<Vec<_>>(),
            "events": self.events,
            "run": run_json(&self.run, self.period),
        })
    }
}

fn run_json(r: &RunState, period: f64) -> Value {
    json!({
        "k": r.k,
        "t": r.k as f64 * period,
        "rms": finite(r.rms),
        "overruns": r.overruns,
        "skipped": r.skipped,
        "dropped": r.dropped,
        "stopped": r.stopped,
    })
}

/// NaN and infinities as JSON `null`.
fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// What the server and this thread share.
pub struct Shared {
    /// The page's state.
    pub info: Mutex<Info>,
    /// Every open stream's events.
    pub events: broadcast::Sender<Event>,
    /// The last [`WINDOW_S`] of data batches, for a stream that connects.
    pub recent: Mutex<VecDeque<(u64, Arc<str>)>>,
    /// Requests to the loop (the lock is between the server's handlers only; the loop
    /// holds the other end of the ring).
    pub requests: Mutex<rtrb::Producer<TuneRequest>>,
    /// Request numbers.
    pub next_id: AtomicU64,
    /// The stop button's flag (the loop polls it).
    pub stop: Arc<AtomicBool>,
    /// Open streams.
    pub streams: AtomicUsize,
    /// Streams that have sent the `end` event.
    pub streams_ended: AtomicUsize,
    /// The run has ended (no more events after `end`).
    pub ended: AtomicBool,
    /// The check instance (`None`: nothing is tunable).
    pub shadow: Option<Shadow>,
    /// Requests the check instance refused (they never reached the loop), for this
    /// thread to log and announce as it does the loop's outcomes.
    pub refusals: Mutex<Vec<TuneOutcome>>,
    /// Held by a tuning request from its check to its place in the queue.
    pub tune_order: tokio::sync::Mutex<()>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared").finish_non_exhaustive()
    }
}

/// The collector thread.
#[derive(Debug)]
pub struct Collector {
    handle: JoinHandle<()>,
    finish: Arc<Mutex<Option<String>>>,
}

impl Collector {
    /// Drain what is left, announce the stop (`stop_text`) to every stream, and end.
    pub fn finish(self, stop_text: &str) {
        if let Ok(mut f) = self.finish.lock() {
            *f = Some(stop_text.to_string());
        }
        let _ = self.handle.join();
    }
}

/// The tuning log next to the run's log: `run.csv` -> `run.tune.csv`.
pub fn tune_log_path(log: &Path) -> PathBuf {
    let stem = log.file_stem().map(|s| s.to_string_lossy().into_owned());
    log.with_file_name(format!("{}.tune.csv", stem.unwrap_or_else(|| "log".into())))
}

/// Start the thread. `tune_log`: the tuning events' CSV (created now, so a bad path
/// fails before the loop).
pub fn start(
    ends: ScopeEnds,
    info: Info,
    shadow: Option<Shadow>,
    tune_log: &Path,
) -> Result<(Arc<Shared>, Collector), String> {
    let mut file = File::create(tune_log)
        .map_err(|e| format!("cannot create the tuning log {}: {e}", tune_log.display()))?;
    writeln!(file, "k,t,name,value,status,request,apply_us,reason")
        .map_err(|e| format!("cannot write the tuning log {}: {e}", tune_log.display()))?;
    let ScopeEnds {
        samples,
        requests,
        outcomes,
        stop,
    } = ends;
    let (tx, _) = broadcast::channel(BROADCAST_EVENTS);
    let shared = Arc::new(Shared {
        info: Mutex::new(info),
        events: tx,
        recent: Mutex::new(VecDeque::new()),
        requests: Mutex::new(requests),
        next_id: AtomicU64::new(1),
        stop,
        streams: AtomicUsize::new(0),
        streams_ended: AtomicUsize::new(0),
        ended: AtomicBool::new(false),
        shadow,
        refusals: Mutex::new(Vec::new()),
        tune_order: tokio::sync::Mutex::new(()),
    });
    let finish = Arc::new(Mutex::new(None));
    let (s2, f2) = (shared.clone(), finish.clone());
    let handle = std::thread::Builder::new()
        .name("flexjoint-scope".into())
        .spawn(move || run(&s2, samples, outcomes, file, &f2))
        .map_err(|e| format!("cannot start the scope thread: {e}"))?;
    Ok((shared, Collector { handle, finish }))
}

/// The columns of one data batch.
#[derive(Default)]
struct Batch {
    k: Vec<u64>,
    cols: [Vec<f32>; 10],
}

/// The batch's column names, in [`Batch::cols`] order.
const COLS: [&str; 10] = [
    "y", "y_m", "u_m", "u", "est", "e_hat", "sigma", "late_us", "work_us", "skipped",
];

impl Batch {
    fn add(&mut self, s: &Sample) {
        self.k.push(s.k);
        let v = [
            s.y,
            s.y_m,
            s.u_m,
            s.u,
            s.y - s.x_hat1,
            s.e_hat1,
            s.sigma,
            s.late_ns as f64 / 1e3,
            s.work_ns as f64 / 1e3,
            s.skipped as f64,
        ];
        for (c, x) in self.cols.iter_mut().zip(v) {
            c.push(x as f32);
        }
    }

    /// The batch as JSON (f32: 7 significant digits are plenty for a plot), emptied.
    fn take_json(&mut self) -> (u64, Arc<str>) {
        // serialized as f32 (shortest digits for an f32), not through serde_json's
        // f64 `Value`; NaN as null
        let mut m: Vec<(&str, Vec<Option<f32>>)> = Vec::with_capacity(COLS.len());
        for (name, c) in COLS.iter().zip(&self.cols) {
            m.push((
                name,
                c.iter().map(|x| x.is_finite().then_some(*x)).collect(),
            ));
        }
        let mut text = format!(
            "{{\"k\":{}",
            serde_json::to_string(&self.k).unwrap_or_default()
        );
        for (name, v) in &m {
            text += &format!(
                ",\"{name}\":{}",
                serde_json::to_string(v).unwrap_or_default()
            );
        }
        text.push('}');
        let n = self.k.len() as u64;
        self.k.clear();
        for c in &mut self.cols {
            c.clear();
        }
        (n, text.into())
    }
}

fn run(
    shared: &Shared,
    mut samples: rtrb::Consumer<Sample>,
    mut outcomes: rtrb::Consumer<TuneOutcome>,
    mut file: File,
    finish: &Mutex<Option<String>>,
) {
    let mut batch = Batch::default();
    let mut last_state = Instant::now();
    let (period, window) = {
        let info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
        (info.period, (WINDOW_S / info.period).ceil() as u64)
    };
    let mut in_recent = 0u64;
    loop {
        // read the flag first: whatever the loop pushed before it ended is drained below
        let stop_text = finish.lock().ok().and_then(|f| f.clone());
        let mut last: Option<Sample> = None;
        while let Ok(s) = samples.pop() {
            batch.add(&s);
            last = Some(s);
        }
        if let Some(s) = last {
            let mut info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
            info.run.k = s.k;
            info.run.rms = s.rms;
            info.run.overruns = s.overruns;
            info.run.dropped = s.dropped;
        }
        if !batch.k.is_empty() {
            let skipped: f64 = batch.cols[9].iter().map(|&x| f64::from(x)).sum();
            let (n, data) = batch.take_json();
            {
                let mut info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
                info.run.skipped += skipped as u64;
            }
            let mut recent = shared.recent.lock().unwrap_or_else(|e| e.into_inner());
            recent.push_back((n, data.clone()));
            in_recent += n;
            while in_recent > window + n {
                match recent.pop_front() {
                    Some((m, _)) => in_recent -= m,
                    None => break,
                }
            }
            drop(recent);
            let _ = shared.events.send(("data", data));
        }
        let refused =
            std::mem::take(&mut *shared.refusals.lock().unwrap_or_else(|e| e.into_inner()));
        let from_loop = std::iter::from_fn(|| outcomes.pop().ok());
        for o in refused.into_iter().chain(from_loop) {
            if o.result.is_err() && o.apply_ns.is_some() {
                // the loop refused what the check instance accepted: put the value in
                // force back there
                if let Some(sh) = &shared.shadow {
                    sh.restore(o.request.vr, o.request.previous);
                }
            }
            let ev = outcome(shared, &o, period);
            let _ = writeln!(
                file,
                "{},{},{},{},{},{},{},{}",
                o.k,
                seconds(o.k, period),
                ev["name"].as_str().unwrap_or(""),
                o.request.value,
                if o.result.is_ok() {
                    "applied"
                } else {
                    "refused"
                },
                o.request.id,
                o.apply_ns
                    .map_or(String::new(), |ns| format!("{:.1}", ns as f64 / 1e3)),
                o.result
                    .as_ref()
                    .err()
                    .map_or(String::new(), |r| csv_text(r)),
            );
            let _ = file.flush();
            let _ = shared.events.send(("tune", ev.to_string().into()));
        }
        if stop_text.is_some() || last_state.elapsed() >= Duration::from_millis(250) {
            let mut info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(t) = &stop_text {
                info.run.stopped = Some(t.clone());
            }
            let state = json!({
                "run": run_json(&info.run, period),
                "u_limits": [info.u_limits.0, info.u_limits.1],
            });
            drop(info);
            let name = if stop_text.is_some() { "end" } else { "state" };
            if stop_text.is_some() {
                shared.ended.store(true, Ordering::SeqCst);
            }
            let _ = shared.events.send((name, state.to_string().into()));
            last_state = Instant::now();
        }
        if stop_text.is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Record a tuning outcome in the page's state; the event as JSON.
fn outcome(shared: &Shared, o: &TuneOutcome, period: f64) -> Value {
    let mut info = shared.info.lock().unwrap_or_else(|e| e.into_inner());
    let i = o.request.index;
    let name = info
        .tunables
        .get(i)
        .map_or(String::new(), |t| t.name.clone());
    if o.result.is_ok() {
        if let Some(t) = info.tunables.get_mut(i) {
            t.value = o.request.value;
        }
        match name.as_str() {
            "u_min" => info.u_limits.0 = o.request.value,
            "u_max" => info.u_limits.1 = o.request.value,
            _ => {}
        }
    }
    let ev = json!({
        "id": o.request.id,
        "name": name,
        "value": o.request.value,
        "k": o.k,
        "t": o.k as f64 * period,
        "status": if o.result.is_ok() { "applied" } else { "refused" },
        "reason": o.result.as_ref().err(),
        "apply_us": o.apply_ns.map(|ns| ns as f64 / 1e3),
        "tunables": info.tunables.iter().map(|t| json!({"name": t.name, "value": t.value})).collect::<Vec<_>>(),
    });
    info.events.push_back(ev.clone());
    while info.events.len() > MAX_EVENTS {
        info.events.pop_front();
    }
    ev
}

/// `k * period` in seconds without the rounding noise of the product (ns resolution).
fn seconds(k: u64, period: f64) -> String {
    let s = format!("{:.9}", k as f64 * period);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A reason as one CSV field (quoted, quotes doubled, one line).
fn csv_text(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\"").replace(['\n', '\r'], " "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tune_log_beside_the_log() {
        assert_eq!(
            tune_log_path(Path::new("/x/run.csv")),
            Path::new("/x/run.tune.csv")
        );
        assert_eq!(tune_log_path(Path::new("run")), Path::new("run.tune.csv"));
    }

    #[test]
    fn batch_json_has_every_column_and_nan_as_null() {
        let mut b = Batch::default();
        let s = Sample {
            k: 7,
            y: 0.5,
            y_m: 0.25,
            u_m: 1.0,
            u: -0.5,
            x_hat1: 0.5,
            e_hat1: f64::NAN,
            sigma: 2.0,
            late_ns: 1500,
            work_ns: 20_000,
            overruns: 0,
            skipped: 1,
            rms: 0.1,
            dropped: 0,
        };
        b.add(&s);
        let (n, j) = b.take_json();
        assert_eq!(n, 1);
        let v: Value = serde_json::from_str(&j).unwrap();
        assert_eq!(v["k"], json!([7]));
        assert_eq!(v["y"], json!([0.5]));
        assert_eq!(v["est"], json!([0.0]));
        assert_eq!(v["e_hat"], json!([null]));
        assert_eq!(v["late_us"], json!([1.5]));
        assert_eq!(v["work_us"], json!([20.0]));
        assert_eq!(v["skipped"], json!([1.0]));
        for c in COLS {
            assert!(v[c].is_array(), "{c}");
        }
        assert!(b.k.is_empty());
    }
}
