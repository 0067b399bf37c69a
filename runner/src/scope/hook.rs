//! The real-time thread's side of the scope: [`ScopeHook`], the loop's
//! [`PeriodHook`]. Three preallocated lock-free single-producer single-consumer rings
//! (`rtrb`) connect it to the scope's own thread: samples out, tuning requests in,
//! their outcomes out. Every push and pop is wait-free and allocation-free; a full ring
//! drops (samples: counted and shown) instead of waiting.

use std::borrow::Cow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::controller::ControllerFmu;
use crate::logging::Record;
use crate::runloop::{PeriodHook, Summary};

/// Samples the ring holds (8 s at 1 kHz; the scope thread drains it every 20 ms).
pub const SAMPLE_RING: usize = 8192;

/// Tuning requests queued at most (a full queue refuses the request: "busy").
pub const TUNE_QUEUE: usize = 8;

/// One period as the scope draws it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The sample index (`t = k h`).
    pub k: u64,
    /// Measured link angle (rad).
    pub y: f64,
    /// Reference model output (rad).
    pub y_m: f64,
    /// Reference (rad).
    pub u_m: f64,
    /// Command (A).
    pub u: f64,
    /// The first estimate `x_hat[1]` (NaN if the FMU has none).
    pub x_hat1: f64,
    /// The first disturbance estimate `e_hat[1]` (NaN if none).
    pub e_hat1: f64,
    /// The sliding variable (NaN if none).
    pub sigma: f64,
    /// Wake-up (sample) lateness (ns).
    pub late_ns: i64,
    /// Work of the period (ns).
    pub work_ns: i64,
    /// Overruns so far.
    pub overruns: u64,
    /// Periods skipped right before this one.
    pub skipped: u64,
    /// RMS of `y - y_m` so far (rad).
    pub rms: f64,
    /// Samples the ring dropped so far (the scope thread fell behind).
    pub dropped: u64,
}

/// A change of a tunable parameter, from the page to the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuneRequest {
    /// The request's number (the page's reference to it).
    pub id: u64,
    /// Index into the run's tunables.
    pub index: usize,
    /// Its value reference.
    pub vr: u32,
    /// The value, already within the `--tune` limits (and accepted by the check
    /// instance, [`super::shadow`]).
    pub value: f64,
    /// The value in force before it (on the check instance, when it was checked).
    pub previous: f64,
}

/// What the loop did with a [`TuneRequest`].
#[derive(Debug, Clone, PartialEq)]
pub struct TuneOutcome {
    /// The request.
    pub request: TuneRequest,
    /// The sample from which the value is in force (set before that period's deadline);
    /// for a value the check instance refused, the last sample when it was refused.
    pub k: u64,
    /// `Err(reason)`: the FMU refused it (its state unchanged). The loop's own reason is
    /// a fixed text (it allocates nothing); the check instance's is the FMU's message.
    pub result: Result<(), Cow<'static, str>>,
    /// How long the loop's `fmi2SetReal` / `fmi3SetFloat64` took (ns; `None`: the value
    /// never reached the loop). A new `k` is checked by the FMU designing the controller
    /// again, in the idle time before the period's deadline.
    pub apply_ns: Option<i64>,
}

/// The loop's end of the rings (see the module documentation).
pub struct ScopeHook {
    samples: rtrb::Producer<Sample>,
    requests: rtrb::Consumer<TuneRequest>,
    outcomes: rtrb::Producer<TuneOutcome>,
    stop: Arc<AtomicBool>,
    /// Where `x_hat[1]`, `e_hat[1]`, `sigma` are in [`Record::out`].
    idx: [Option<usize>; 3],
    /// The loop period (s): `k = t / period`.
    period: f64,
    dropped: u64,
}

impl std::fmt::Debug for ScopeHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScopeHook")
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

/// The scope thread's end of the rings.
pub struct ScopeEnds {
    /// Samples from the loop.
    pub samples: rtrb::Consumer<Sample>,
    /// Requests to the loop.
    pub requests: rtrb::Producer<TuneRequest>,
    /// Outcomes from the loop.
    pub outcomes: rtrb::Consumer<TuneOutcome>,
    /// Set by the stop button.
    pub stop: Arc<AtomicBool>,
}

/// The rings (allocated here, before the loop), for an FMU with outputs `out_names`
/// run at `period` (s).
pub fn channel(out_names: &[String], period: f64) -> (ScopeHook, ScopeEnds) {
    let (sp, sc) = rtrb::RingBuffer::new(SAMPLE_RING);
    let (rp, rc) = rtrb::RingBuffer::new(TUNE_QUEUE);
    // as many outcomes as requests can be in flight, and then some
    let (op, oc) = rtrb::RingBuffer::new(2 * TUNE_QUEUE);
    let stop = Arc::new(AtomicBool::new(false));
    let find = |n: &str| out_names.iter().position(|o| o == n);
    (
        ScopeHook {
            samples: sp,
            requests: rc,
            outcomes: op,
            stop: stop.clone(),
            idx: [find("x_hat[1]"), find("e_hat[1]"), find("sigma")],
            period,
            dropped: 0,
        },
        ScopeEnds {
            samples: sc,
            requests: rp,
            outcomes: oc,
            stop,
        },
    )
}

impl PeriodHook for ScopeHook {
    fn before_period(&mut self, k: u64, fmu: &mut ControllerFmu) {
        // at most one change a period (bounded work), and only if its outcome can be
        // reported: nothing is applied that the page would not hear of
        if self.outcomes.slots() == 0 {
            return;
        }
        if let Ok(request) = self.requests.pop() {
            let t0 = Instant::now();
            let result = fmu
                .set_tunable(request.vr, request.value)
                .map_err(Cow::Borrowed);
            let apply_ns = i64::try_from(t0.elapsed().as_nanos()).unwrap_or(i64::MAX);
            let _ = self.outcomes.push(TuneOutcome {
                request,
                k,
                result,
                apply_ns: Some(apply_ns),
            });
        }
    }

    fn after_period(&mut self, rec: &Record, sum: &Summary) {
        let at = |i: Option<usize>| i.map_or(f64::NAN, |i| rec.out[i]);
        let s = Sample {
            k: (rec.t / self.period).round() as u64,
            y: rec.y,
            y_m: rec.out[1],
            u_m: rec.u_m,
            u: rec.out[0],
            x_hat1: at(self.idx[0]),
            e_hat1: at(self.idx[1]),
            sigma: at(self.idx[2]),
            late_ns: rec.late_ns,
            work_ns: rec.work_ns,
            overruns: rec.overruns,
            skipped: rec.skipped,
            rms: sum.rms(),
            dropped: self.dropped,
        };
        if self.samples.push(s).is_err() {
            self.dropped += 1;
        }
    }

    fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}
