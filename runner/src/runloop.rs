//! The fixed-period loop, its safety stops and the run summary.
//!
//! Every period `k` (deadline `t0 + k h` on the monotonic clock, waited for by
//! [`rt::Waiter`]: the OS sleep to a margin before the deadline, then a spin):
//!
//! 1. read the encoder(s) ([`JointIo::read`]; again if the read stalled past the next
//!    deadline, see below); check the link / motor angle limits;
//! 2. set `y` and `u_m` on the FMU and get `u` (predictor form: `u_k` does not depend
//!    on `y_k`, so the read-to-write path is short) and the estimates;
//! 3. check `u` (finite, `|u| <= max_current`), write it, reload the watchdog;
//! 4. `fmi2DoStep(t_k, h)` (the observer update, off the read-to-write path).
//!
//! **Overrun policy.** A period whose work ends after the next deadline is an
//! *overrun*. When the loop wakes up one or more whole periods late (a stall: in the
//! work, in the sleep, anywhere), more than `max_skip` missed periods are a safety trip
//! (the FMU's samples inside one long step compute commands that were never applied,
//! against a stale `y`, so its estimates after a long stall are not trustworthy:
//! measured in runner/README.md), and up to `max_skip` missed periods are *skipped*:
//! they are not run
//! back to back (that burst would hand the controller samples microseconds apart
//! labelled `T_s` apart, against an encoder many counts ahead, and drive the command
//! to saturation), the output stayed physically held at the last command over them, and
//! the FMU is advanced over them with one `fmi2DoStep(t_k, m T_s)` (the controller FMU
//! runs every sample of `[t, t + h)` with its inputs held). The next sample is then the
//! one whose deadline just passed, less than one period late, so FMU time, reference
//! time and wall time stay equal and the controller sees one late sample, correctly
//! labelled. A stall inside the encoder read is caught after it: a read that ends a
//! period or more after its deadline latched its sample at an unknown time up to then,
//! so that sample is dropped (the period counts as an overrun), the periods missed are
//! skipped the same way and the sensors are read again; every sample used was latched
//! less than one period after its label (`late_ns + read_ns` in the log).
//! A period with skipped periods before it counts as an overrun too, and
//! `max_overruns` consecutive overruns trip a safety stop; on HIL the hardware watchdog
//! trips a stall longer than its timeout.
//!
//! Any failure in the loop (limit, non-finite `u`, an FMU call that does not return
//! `fmi2OK`, an I/O error, overruns) is a safety trip, and the period that tripped is
//! logged (column `stop` = 1) with what it measured so far; a stop signal (SIGINT,
//! SIGTERM, SIGHUP, SIGQUIT) stops the loop within one period. The caller then stops
//! the I/O (output 0, watchdog stopped, card closed; see [`crate::io::JointIo::stop`])
//! on every path.
//!
//! A [`PeriodHook`] (the live scope, [`crate::scope`]) is called before each period's
//! deadline (queued parameter changes, effective from that sample) and after its work
//! (the record published); its stop button stops the loop as SIGINT does.

use crate::controller::ControllerFmu;
use crate::io::JointIo;
use crate::logging::{Histogram, LogSink, MAX_OUT, Record};
use crate::reference::Reference;
use crate::rt;

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// `--duration` reached.
    Completed,
    /// A stop request: a signal on Linux (its number: SIGINT, SIGTERM, SIGHUP or
    /// SIGQUIT), a console control event on Windows ([`rt::signal_name`]).
    Signal(i32),
    /// A safety trip, with the reason.
    Trip(String),
    /// The stop button of the live scope ([`PeriodHook::stop_requested`]): the same
    /// stop as SIGINT (exit code 130).
    Button,
}

impl Stop {
    /// The process exit code: 0 completed, 3 safety trip, and for a stop request
    /// [`rt::signal_exit_code`] (Linux: 128 + the signal number, 129 SIGHUP, 130
    /// SIGINT, 131 SIGQUIT, 143 SIGTERM; Windows: the codes of runner/README.md).
    pub fn exit_code(&self) -> u8 {
        match self {
            Stop::Completed => 0,
            Stop::Trip(_) => 3,
            Stop::Signal(s) => rt::signal_exit_code(*s),
            Stop::Button => 128 + 2,
        }
    }
}

/// What the loop calls at every period boundary besides its own work: the live scope
/// ([`crate::scope`]). Every method runs on the real-time thread and must neither
/// block, lock nor allocate.
pub trait PeriodHook {
    /// Before period `k`'s deadline (the loop is idle until then): apply the parameter
    /// changes queued since the last period, effective from sample `k` on.
    fn before_period(&mut self, k: u64, fmu: &mut ControllerFmu);
    /// After period `k`'s work: its record and the statistics so far.
    fn after_period(&mut self, rec: &Record, sum: &Summary);
    /// The operator asked to stop (the scope's stop button): the loop stops within one
    /// period, as on SIGINT.
    fn stop_requested(&self) -> bool;
}

/// The first stop request: a stop signal, else the hook's stop button.
fn stop_request(hook: &Option<&mut dyn PeriodHook>) -> Option<Stop> {
    match rt::stop_signal() {
        0 if hook.as_ref().is_some_and(|h| h.stop_requested()) => Some(Stop::Button),
        0 => None,
        sig => Some(Stop::Signal(sig)),
    }
}

/// Loop settings.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Period (s); equal to the FMU's `sample_period`.
    pub period: f64,
    /// Stop after this long (s); `None` = until a signal.
    pub duration: Option<f64>,
    /// Reference signal `u_m(t)`.
    pub reference: Reference,
    /// `|u|` above this trips (A).
    pub max_current: f64,
    /// `|link angle|` above this trips (rad).
    pub max_link_angle: f64,
    /// `|motor angle|` above this trips (rad), when the backend measures it.
    pub max_motor_angle: f64,
    /// Consecutive overruns that trip.
    pub max_overruns: u32,
    /// A stall that misses more periods than this trips (fewer are skipped).
    pub max_skip: u64,
    /// Run as fast as possible (offline simulation; no sleeping, no overruns).
    pub fast: bool,
    /// Log every this many periods (`k mod log_every == 0`); 0 = no per-period rows.
    /// The period that trips a safety stop is always logged.
    pub log_every: u64,
    /// How the wait for each deadline ends (the spin after the OS sleep).
    pub spin: rt::Spin,
    /// Test hook: make `fmi2DoStep` fail at the first sample `>=` this (a wrong
    /// communication point).
    pub inject_fmu_error_at: Option<u64>,
    /// Test hook: replace the FMU's `u` by NaN at the first sample `>=` this.
    pub inject_fmu_nan_at: Option<u64>,
    /// Test hook: panic in the loop at the first sample `>=` this, after the period's
    /// command was written (the output energized): the caught-panic stop path.
    pub inject_panic_at: Option<u64>,
}

/// Statistics of a run, kept by the loop without allocation.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Periods completed.
    pub periods: u64,
    /// Sum of `(y - y_m)^2`.
    pub sum_e2: f64,
    /// Sum of `(q_l_true - y_m)^2` (emulation), and its count.
    pub sum_e2_true: f64,
    /// Samples in `sum_e2_true`.
    pub n_true: u64,
    /// Largest `|u|` written (A).
    pub max_abs_u: f64,
    /// Overruns in total.
    pub overruns: u64,
    /// Longest run of consecutive overruns.
    pub max_consecutive_overruns: u32,
    /// Periods skipped after stalls (missed deadlines).
    pub skipped: u64,
    /// Stalls after which periods were skipped.
    pub skip_events: u64,
    /// The longest skip (periods).
    pub max_skip: u64,
    /// Wake-up latency (wake time minus deadline).
    pub late: Histogram,
    /// Duration of the sensor read of the sample used (its start to its end).
    pub read: Histogram,
    /// `|actual period - nominal period|` between consecutive wake-ups.
    pub period_jitter: Histogram,
    /// The loop's own work per period (wake-up to the end of `fmi2DoStep`).
    pub work: Histogram,
    /// Log rows dropped because the writer fell behind.
    pub dropped_rows: u64,
    /// The period the loop stopped in: for a safety trip the tripping period (the
    /// logged row with `stop` = 1), otherwise the first period not run (completed: the
    /// duration's periods; a stop signal: the period it arrived before or in).
    pub stop_period: u64,
    /// What the spin did (real-time runs).
    pub spin: Option<rt::SpinReport>,
    /// The loop's wall time, its first deadline to its end (ns).
    pub wall_ns: i64,
    /// The loop thread's CPU time over the same span (ns).
    pub cpu_ns: i64,
}

impl Summary {
    fn new() -> Self {
        Summary {
            periods: 0,
            sum_e2: 0.0,
            sum_e2_true: 0.0,
            n_true: 0,
            max_abs_u: 0.0,
            overruns: 0,
            max_consecutive_overruns: 0,
            skipped: 0,
            skip_events: 0,
            max_skip: 0,
            late: Histogram::new(),
            read: Histogram::new(),
            period_jitter: Histogram::new(),
            work: Histogram::new(),
            dropped_rows: 0,
            stop_period: 0,
            spin: None,
            wall_ns: 0,
            cpu_ns: 0,
        }
    }

    /// One more overrun, and one more in the current run of `consecutive` ones.
    fn count_overrun(&mut self, consecutive: &mut u32) {
        self.overruns += 1;
        *consecutive += 1;
        self.max_consecutive_overruns = self.max_consecutive_overruns.max(*consecutive);
    }

    /// RMS of the model-following error `y - y_m` on the measured angle (rad).
    pub fn rms(&self) -> f64 {
        if self.periods == 0 {
            f64::NAN
        } else {
            (self.sum_e2 / self.periods as f64).sqrt()
        }
    }

    /// RMS of `q_l - y_m` on the true link angle, if the backend knows it.
    pub fn rms_true(&self) -> Option<f64> {
        (self.n_true > 0).then(|| (self.sum_e2_true / self.n_true as f64).sqrt())
    }

    /// The summary as text lines.
    pub fn render(&self, fast: bool) -> String {
        let us = |ns: i64| ns as f64 / 1000.0;
        let mut s = format!(
            "periods: {}\nRMS model-following error (y - y_m, measured): {:.4e} rad\n",
            self.periods,
            self.rms()
        );
        if let Some(r) = self.rms_true() {
            s += &format!("RMS model-following error (true link angle): {r:.4e} rad\n");
        }
        s += &format!("max |u|: {:.4} A\n", self.max_abs_u);
        if fast {
            s += "timing: --fast (offline, no deadlines)\n";
        } else {
            s += &format!(
                "overruns: {} (longest run {})\n",
                self.overruns, self.max_consecutive_overruns
            );
            s += &format!(
                "skipped periods: {} in {} stall(s) (longest {})\n",
                self.skipped, self.skip_events, self.max_skip
            );
            s += &format!(
                "wake-up latency (jitter) p50/p99/max: {:.1} / {:.1} / {:.1} us\n",
                us(self.late.quantile_ns(0.5)),
                us(self.late.quantile_ns(0.99)),
                us(self.late.max_ns())
            );
            s += &format!(
                "sensor read p50/p99/max: {:.1} / {:.1} / {:.1} us\n",
                us(self.read.quantile_ns(0.5)),
                us(self.read.quantile_ns(0.99)),
                us(self.read.max_ns())
            );
            s += &format!(
                "period deviation p50/p99/max: {:.1} / {:.1} / {:.1} us\n",
                us(self.period_jitter.quantile_ns(0.5)),
                us(self.period_jitter.quantile_ns(0.99)),
                us(self.period_jitter.max_ns())
            );
            if let Some(r) = &self.spin {
                s += &render_spin(r, self.wall_ns, self.cpu_ns);
            }
        }
        s += &format!(
            "loop work per period p50/p99/max: {:.1} / {:.1} / {:.1} us\n",
            us(self.work.quantile_ns(0.5)),
            us(self.work.quantile_ns(0.99)),
            us(self.work.max_ns())
        );
        if self.dropped_rows > 0 {
            s += &format!(
                "log rows dropped (writer too slow): {}\n",
                self.dropped_rows
            );
        }
        s
    }
}

/// The spin's and the loop thread's CPU cost, as summary lines.
fn render_spin(r: &rt::SpinReport, wall_ns: i64, cpu_ns: i64) -> String {
    let pct = |ns: i64| 100.0 * ns as f64 / wall_ns.max(1) as f64;
    let mut s = match r.spin {
        rt::Spin::Off => "spin: off (--no-spin)\n".to_string(),
        spin => format!(
            "spin: margin {:.1} us ({}), {} spins, {:.1} % of the wall time spinning; OS sleep past the deadline {} time(s)\n",
            r.margin_ns as f64 / 1000.0,
            if spin == rt::Spin::Auto {
                "learned"
            } else {
                "--spin-us"
            },
            r.spins,
            pct(r.spin_ns),
            r.late_sleeps
        ),
    };
    s += &format!("loop thread CPU: {:.1} % of one core\n", pct(cpu_ns));
    s
}

/// Run the loop until the duration, a signal or a trip. The I/O must have been
/// started; the caller stops it afterwards whatever this returns.
pub fn run(
    cfg: &LoopConfig,
    fmu: &mut ControllerFmu,
    io: &mut dyn JointIo,
    log: &mut LogSink,
) -> (Stop, Summary) {
    run_with(cfg, fmu, io, log, None)
}

/// [`run`] with a [`PeriodHook`] called at every period boundary (the live scope).
pub fn run_with(
    cfg: &LoopConfig,
    fmu: &mut ControllerFmu,
    io: &mut dyn JointIo,
    log: &mut LogSink,
    hook: Option<&mut dyn PeriodHook>,
) -> (Stop, Summary) {
    let mut sum = Summary::new();
    let h_ns = (cfg.period * 1e9).round() as i64;
    let cpu0 = rt::thread_cpu_ns();
    let mut clock = Clock {
        waiter: rt::Waiter::new(cfg.spin, h_ns).0,
        // first deadline: two periods from now, so the setup does not count as latency
        t0: rt::now_ns() + 2 * h_ns,
    };
    let stop = run_inner(cfg, fmu, io, log, &mut sum, hook, &mut clock);
    sum.dropped_rows = log.dropped();
    sum.wall_ns = rt::now_ns() - clock.t0;
    sum.cpu_ns = rt::thread_cpu_ns() - cpu0;
    if !cfg.fast {
        sum.spin = Some(clock.waiter.report());
    }
    (stop, sum)
}

/// The loop's deadlines: the first one, `t0` (ns on the monotonic clock), and the
/// waiter that sleeps and spins to each.
struct Clock {
    waiter: rt::Waiter,
    t0: i64,
}

fn run_inner(
    cfg: &LoopConfig,
    fmu: &mut ControllerFmu,
    io: &mut dyn JointIo,
    log: &mut LogSink,
    sum: &mut Summary,
    mut hook: Option<&mut dyn PeriodHook>,
    clock: &mut Clock,
) -> Stop {
    let t0 = clock.t0;
    let h = cfg.period;
    let h_ns = (h * 1e9).round() as i64;
    let n_out = fmu.output_names().len();
    let steps = cfg.duration.map(|d| (d / h).round() as u64);
    let mut consecutive = 0u32;
    let mut fmu_error_injected = false;
    let mut nan_injected = false;
    let mut prev_wake: Option<i64> = None;
    // the sample index of the next period; the FMU's time is always k h here
    let mut k: u64 = 0;
    loop {
        sum.stop_period = k;
        if let Some(stop) = stop_request(&hook) {
            return stop;
        }
        if steps.is_some_and(|n| k >= n) {
            return Stop::Completed;
        }
        if let Some(h) = hook.as_mut() {
            h.before_period(k, fmu);
        }
        let mut deadline = t0 + k as i64 * h_ns;
        let wake = if cfg.fast {
            rt::now_ns()
        } else {
            match clock.waiter.wait_until(deadline) {
                rt::Wake::At(now) => now,
                rt::Wake::Stopped(sig) => return Stop::Signal(sig),
            }
        };
        // The period's log row, filled in as the period goes (NaN = not reached).
        let mut rec = Record {
            t: k as f64 * h,
            y: f64::NAN,
            u_m: f64::NAN,
            out: [f64::NAN; MAX_OUT],
            q_m: f64::NAN,
            q_l_true: f64::NAN,
            late_ns: 0,
            read_ns: 0,
            work_ns: 0,
            overruns: sum.overruns,
            skipped: 0,
            stop: 0,
        };
        // A safety trip: log the tripping period with what it got to, then stop.
        macro_rules! trip {
            ($($arg:tt)*) => {{
                rec.stop = 1;
                rec.work_ns = rt::now_ns() - wake;
                log.push(rec);
                return Stop::Trip(format!($($arg)*));
            }};
        }
        // Missed deadlines (a stall): skip the missed periods, the FMU advanced over
        // them with its inputs held in one step (module docs, "Overrun policy"). A
        // stall can also happen inside the read: its sample was latched somewhere
        // between the start and the end of the call, a period or more after the
        // deadline it would be labelled with, so it is dropped, the periods missed are
        // skipped the same way, and the sensors are read again.
        let mut behind = 0u64; // periods skipped before this sample
        let mut start = wake; // when the read of the sample used began
        let mut slow_read: Option<i64> = None; // the dropped read's duration (ns)
        let (reading, late, read_ns) = loop {
            let missed = if cfg.fast {
                0
            } else {
                ((start - deadline) / h_ns) as u64
            };
            if missed > 0 {
                if behind == 0 {
                    sum.skip_events += 1;
                }
                if let Some(n) = steps.filter(|&n| k + missed >= n) {
                    // the run's duration ended during the stall: the rest was skipped
                    sum.stop_period = n;
                    sum.skipped += n - k;
                    sum.max_skip = sum.max_skip.max(behind + n - k);
                    return Stop::Completed;
                }
                let t_skip = k as f64 * h;
                let total = behind + missed;
                if total > cfg.max_skip {
                    sum.stop_period = k + missed;
                    rec.t = (k + missed) as f64 * h;
                    rec.skipped = total;
                    let cause = match slow_read {
                        Some(d) => format!("a sensor read took {:.1} ms", d as f64 / 1e6),
                        None => "the loop woke late".to_string(),
                    };
                    trip!(
                        "stall: {total} periods missed (> --max-skip {}) at t = {:.3} s (period {}), {cause}: the controller's estimates are no longer trustworthy",
                        cfg.max_skip,
                        rec.t,
                        k + missed
                    );
                }
                if let Err(e) = fmu.step(t_skip, missed as f64 * h) {
                    trip!(
                        "FMU error skipping {missed} missed periods at t = {t_skip:.3} s (period {k}): {e}"
                    );
                }
                k += missed;
                sum.stop_period = k;
                behind = total;
                deadline = t0 + k as i64 * h_ns;
                rec.t = k as f64 * h;
                rec.skipped = behind;
                sum.skipped += missed;
                sum.max_skip = sum.max_skip.max(behind);
            }
            let t = rec.t;
            let reading = match io.read(t) {
                Ok(r) => r,
                Err(e) => trip!("I/O error at t = {t:.3} s (period {k}): {e}"),
            };
            if cfg.fast {
                break (reading, 0, 0);
            }
            let end = rt::now_ns();
            if end - deadline < h_ns {
                break (reading, start - deadline, end - start);
            }
            // the period overran without a command: count it, so that reads that
            // keep taking a period or more trip --max-overruns instead of looping
            slow_read = Some(end - start);
            sum.count_overrun(&mut consecutive);
            rec.overruns = sum.overruns;
            if consecutive >= cfg.max_overruns {
                trip!(
                    "{consecutive} consecutive overruns (--max-overruns {}): the sensor read of period {k} took {:.1} us, ending {:.1} us after its next deadline",
                    cfg.max_overruns,
                    (end - start) as f64 / 1000.0,
                    (end - deadline - h_ns) as f64 / 1000.0
                );
            }
            // each read again comes a period or more later: a stop signal still ends
            // the loop within one period of it
            if let Some(stop) = stop_request(&hook) {
                return stop;
            }
            start = end;
        };
        rec.late_ns = late;
        rec.read_ns = read_ns;
        let t = rec.t;

        rec.y = reading.y;
        rec.q_m = reading.q_m.unwrap_or(f64::NAN);
        rec.q_l_true = reading.q_l_true.unwrap_or(f64::NAN);
        if !reading.y.is_finite() || reading.y.abs() > cfg.max_link_angle {
            trip!(
                "link angle limit: |y| = {:.4} rad > --max-link-angle {} rad at t = {t:.3} s (period {k})",
                reading.y.abs(),
                cfg.max_link_angle
            );
        }
        if let Some(qm) = reading.q_m {
            if !qm.is_finite() || qm.abs() > cfg.max_motor_angle {
                trip!(
                    "motor angle limit: |q_m| = {:.4} rad > --max-motor-angle {} rad at t = {t:.3} s (period {k})",
                    qm.abs(),
                    cfg.max_motor_angle
                );
            }
        }
        let u_m = cfg.reference.at(t);
        rec.u_m = u_m;
        if let Err(e) = fmu.exchange(reading.y, u_m, &mut rec.out[..n_out]) {
            trip!("FMU error at t = {t:.3} s (period {k}): {e}");
        }
        if !nan_injected && cfg.inject_fmu_nan_at.is_some_and(|at| k >= at) {
            nan_injected = true;
            rec.out[0] = f64::NAN;
        }
        let u = rec.out[0];
        if !u.is_finite() {
            trip!("non-finite control u = {u} at t = {t:.3} s (period {k})");
        }
        if u.abs() > cfg.max_current {
            trip!(
                "current limit: |u| = {:.4} A > --max-current {} A at t = {t:.3} s (period {k})",
                u.abs(),
                cfg.max_current
            );
        }
        if let Err(e) = io.write(u) {
            trip!("I/O error at t = {t:.3} s (period {k}): {e}");
        }
        if let Err(e) = io.heartbeat() {
            trip!("I/O error at t = {t:.3} s (period {k}): {e}");
        }
        if cfg.inject_panic_at.is_some_and(|at| k >= at) {
            panic!("injected panic at period {k} (--inject-panic-at, a test hook)");
        }
        let t_step = if !fmu_error_injected && cfg.inject_fmu_error_at.is_some_and(|at| k >= at) {
            fmu_error_injected = true;
            t + 1.0
        } else {
            t
        };
        if let Err(e) = fmu.step(t_step, h) {
            trip!("FMU error at t = {t:.3} s (period {k}): {e}");
        }
        let end = rt::now_ns();
        let work = end - wake;
        rec.work_ns = work;

        // statistics
        sum.periods += 1;
        let e = reading.y - rec.out[1];
        sum.sum_e2 += e * e;
        if let Some(q) = reading.q_l_true {
            let et = q - rec.out[1];
            sum.sum_e2_true += et * et;
            sum.n_true += 1;
        }
        sum.max_abs_u = sum.max_abs_u.max(u.abs());
        sum.work.add(work);
        if !cfg.fast {
            sum.late.add(late);
            sum.read.add(read_ns);
            if let Some(p) = prev_wake {
                sum.period_jitter.add((wake - p - h_ns).abs());
            }
            prev_wake = Some(wake);
        }
        let overran = !cfg.fast && (end > deadline + h_ns || behind > 0);
        if overran {
            sum.count_overrun(&mut consecutive);
        } else {
            consecutive = 0;
        }
        rec.overruns = sum.overruns;
        let trips = overran && consecutive >= cfg.max_overruns;
        rec.stop = u8::from(trips);
        if trips || (cfg.log_every != 0 && k % cfg.log_every == 0) {
            log.push(rec);
        }
        if let Some(h) = hook.as_mut() {
            h.after_period(&rec, sum);
        }
        if trips {
            return Stop::Trip(format!(
                "{consecutive} consecutive overruns (--max-overruns {}): period {k} ended {:.1} us after its next deadline{}",
                cfg.max_overruns,
                (end - deadline - h_ns) as f64 / 1000.0,
                if behind > 0 {
                    format!(", after {behind} skipped periods")
                } else {
                    String::new()
                }
            ));
        }
        k += 1;
    }
}
