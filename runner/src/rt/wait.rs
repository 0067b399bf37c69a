//! Waiting for an absolute deadline: the OS sleep ([`super::Sleeper`]) to a margin
//! before it, then a spin on the monotonic clock for the rest.
//!
//! The OS wakes a sleeping thread late by its timer path's latency (on this VM with
//! `SCHED_FIFO`: p50 39-57 us, p99 100-109 us; runner/README.md, "Sample timing"). The
//! spin turns that latency into CPU time: the thread sleeps until `deadline - margin`
//! and polls the clock until the deadline. The margin is `--spin-us`, or learned
//! ([`Spin::Auto`]): every [`WINDOW`] sleeps the OS's own latency (its wake-up time
//! minus the time it was asked for) is measured, and the margin becomes the window's
//! [`MARGIN_QUANTILE`] quantile times [`MARGIN_FACTOR`] plus [`MARGIN_SLACK_NS`],
//! within `[MIN_MARGIN_NS, period / 2]`; it rises at once and falls halfway per
//! window. The spin also polls the stop flag, so a stop request still ends the wait.

use super::{Sleeper, now_ns, stop_signal};

/// Sleeps per learning window of [`Spin::Auto`].
pub const WINDOW: usize = 256;
/// The quantile of the window's OS latencies the margin covers.
pub const MARGIN_QUANTILE: f64 = 0.995;
/// The margin over that quantile (relative).
pub const MARGIN_FACTOR: f64 = 1.25;
/// The margin over that quantile (absolute, ns).
pub const MARGIN_SLACK_NS: i64 = 10_000;
/// The smallest learned margin (ns).
pub const MIN_MARGIN_NS: i64 = 20_000;
/// The first margin of [`Spin::Auto`] before anything was measured (ns; capped at half
/// the period).
pub const INITIAL_MARGIN_NS: i64 = 300_000;

/// How the wait ends: the OS sleep alone, or with a spin before the deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spin {
    /// The OS sleep to the deadline itself (`--no-spin`).
    Off,
    /// Sleep to `deadline - margin` (ns), spin the rest (`--spin-us`).
    Fixed(i64),
    /// As `Fixed`, the margin learned from the measured OS latencies (the default).
    Auto,
}

/// How a wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At or after the deadline, at this time (ns).
    At(i64),
    /// A stop request came first (its number, see [`super::signal_name`]).
    Stopped(i32),
}

/// What the spin cost and achieved over a run, for the summary.
#[derive(Debug, Clone, PartialEq)]
pub struct SpinReport {
    /// The spin setting.
    pub spin: Spin,
    /// The margin at the end of the run (ns; 0 with [`Spin::Off`]).
    pub margin_ns: i64,
    /// Time spent spinning (ns).
    pub spin_ns: i64,
    /// Waits that ended in a spin.
    pub spins: u64,
    /// The OS sleep ended after the deadline itself (the margin was too small).
    pub late_sleeps: u64,
}

/// Waits for absolute deadlines on the monotonic clock (module docs).
pub struct Waiter {
    sleeper: Sleeper,
    spin: Spin,
    margin_ns: i64,
    max_margin_ns: i64,
    window: [i64; WINDOW],
    filled: usize,
    spin_ns: i64,
    spins: u64,
    late_sleeps: u64,
}

impl Waiter {
    /// A waiter for a loop of period `period_ns`, with what its OS sleep is (for the
    /// start report). A fixed margin must be below the period (checked by the caller).
    pub fn new(spin: Spin, period_ns: i64) -> (Waiter, String) {
        let (sleeper, what) = Sleeper::new();
        let max_margin_ns = (period_ns / 2).max(0);
        let margin_ns = match spin {
            Spin::Off => 0,
            Spin::Fixed(m) => m,
            Spin::Auto => INITIAL_MARGIN_NS.min(max_margin_ns),
        };
        let w = Waiter {
            sleeper,
            spin,
            margin_ns,
            max_margin_ns,
            window: [0; WINDOW],
            filled: 0,
            spin_ns: 0,
            spins: 0,
            late_sleeps: 0,
        };
        (w, what)
    }

    /// The current margin (ns).
    pub fn margin_ns(&self) -> i64 {
        self.margin_ns
    }

    /// Wait until `deadline` (ns on the monotonic clock), or a stop request.
    pub fn wait_until(&mut self, deadline: i64) -> Wake {
        let target = deadline - self.margin_ns;
        let mut now = now_ns();
        if now < target {
            loop {
                self.sleeper.sleep_until(target);
                now = now_ns();
                if now >= target {
                    break;
                }
                // woken early by a stop request (or spuriously)
                let sig = stop_signal();
                if sig != 0 {
                    return Wake::Stopped(sig);
                }
            }
            if self.spin != Spin::Off {
                if now >= deadline {
                    self.late_sleeps += 1;
                }
                self.learn(now - target);
            }
        }
        if now >= deadline {
            return Wake::At(now);
        }
        // the spin: poll the clock (and the stop flag) until the deadline
        let start = now;
        self.spins += 1;
        loop {
            std::hint::spin_loop();
            now = now_ns();
            if now >= deadline {
                self.spin_ns += now - start;
                return Wake::At(now);
            }
            let sig = stop_signal();
            if sig != 0 {
                self.spin_ns += now - start;
                return Wake::Stopped(sig);
            }
        }
    }

    /// One more measured OS latency; with [`Spin::Auto`] a full window sets the margin.
    fn learn(&mut self, latency_ns: i64) {
        if self.spin != Spin::Auto {
            return;
        }
        self.window[self.filled] = latency_ns.max(0);
        self.filled += 1;
        if self.filled < WINDOW {
            return;
        }
        self.filled = 0;
        let idx = ((MARGIN_QUANTILE * WINDOW as f64).ceil() as usize).clamp(1, WINDOW) - 1;
        let (_, q, _) = self.window.select_nth_unstable(idx);
        let want = ((*q as f64 * MARGIN_FACTOR) as i64 + MARGIN_SLACK_NS)
            .clamp(MIN_MARGIN_NS.min(self.max_margin_ns), self.max_margin_ns);
        self.margin_ns = if want >= self.margin_ns {
            want
        } else {
            (self.margin_ns + want) / 2
        };
    }

    /// What the spin did so far.
    pub fn report(&self) -> SpinReport {
        SpinReport {
            spin: self.spin,
            margin_ns: self.margin_ns,
            spin_ns: self.spin_ns,
            spins: self.spins,
            late_sleeps: self.late_sleeps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_margin_follows_the_window_quantile() {
        let (mut w, _) = Waiter::new(Spin::Auto, 1_000_000);
        assert_eq!(w.margin_ns(), INITIAL_MARGIN_NS);
        // 255 latencies of 10 us and one outlier of 1 ms: the 99.5 % quantile (the
        // 255th of 256) is 10 us, so the margin falls halfway towards 1.25 * 10 + 10 us
        for i in 0..WINDOW {
            w.learn(if i == 7 { 1_000_000 } else { 10_000 });
        }
        let want = (10_000.0 * MARGIN_FACTOR) as i64 + MARGIN_SLACK_NS;
        assert_eq!(want.max(MIN_MARGIN_NS), 22_500);
        assert_eq!(w.margin_ns(), (INITIAL_MARGIN_NS + 22_500) / 2);
        // a window of 400 us latencies: the margin rises at once, capped at period / 2
        for _ in 0..WINDOW {
            w.learn(400_000);
        }
        assert_eq!(w.margin_ns(), 500_000);
    }

    #[test]
    fn a_fixed_margin_is_not_learned_and_off_never_spins() {
        let (mut w, _) = Waiter::new(Spin::Fixed(50_000), 1_000_000);
        for _ in 0..WINDOW {
            w.learn(400_000);
        }
        assert_eq!(w.margin_ns(), 50_000);
        let (mut off, _) = Waiter::new(Spin::Off, 1_000_000);
        let deadline = now_ns() + 2_000_000;
        assert!(matches!(off.wait_until(deadline), Wake::At(t) if t >= deadline));
        assert_eq!(off.report().spins, 0);
        assert_eq!(off.report().spin_ns, 0);
    }

    #[test]
    fn the_spin_ends_at_the_deadline_not_before() {
        let (mut w, _) = Waiter::new(Spin::Fixed(400_000), 1_000_000);
        for _ in 0..5 {
            let deadline = now_ns() + 1_000_000;
            match w.wait_until(deadline) {
                Wake::At(t) => assert!(t >= deadline),
                Wake::Stopped(s) => panic!("stopped by {s}"),
            }
        }
        let r = w.report();
        // a wait whose OS sleep ended before the deadline spun (the machine may delay a
        // sleep past a 400 us margin, so not every wait must have)
        assert_eq!(r.spins + r.late_sleeps, 5);
    }
}
