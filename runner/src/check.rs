//! `flexjoint-run check`: the wiring check. The I/O is started with the run's own start
//! sequence (HIL: the watchdog armed with its 0 V expiration state), the output is
//! written 0 V every period and the watchdog reloaded, and each encoder is shown live
//! in counts and radians together with the link angle `y` exactly as the controller
//! would get it (`--encoder-invert`, `--link-encoder deflection` applied), so the user
//! can turn the link by hand and see sign, scale and which encoder is which. It stops
//! like a run (duration, a stop signal, an I/O error) with the same stop sequence.
//!
//! The readout lines are printed by a separate thread (the loop only `try_send`s a
//! sample), so a slow or broken terminal never delays the watchdog reload.

use std::sync::mpsc::{Receiver, sync_channel};

use crate::io::{JointIo, Reading};
use crate::out;
use crate::rt;
use crate::runloop::Stop;

fn side(label: &str, e: &Option<crate::io::EncoderSample>) -> String {
    match e {
        Some(e) => format!(
            "{label} enc ch{}: {:>8} counts = {:+.5} rad",
            e.channel, e.counts, e.rad
        ),
        None => format!("{label} enc: -"),
    }
}

/// One readout line: `t = ... s  link enc chN: C counts = R rad  motor enc ...  y = Y rad`.
pub fn line(t: f64, r: &Reading) -> String {
    format!(
        "t = {t:8.3} s  {}  {}  y = {:+.5} rad",
        side("link", &r.link_encoder),
        side("motor", &r.motor_encoder),
        r.y
    )
}

fn printer(rx: Receiver<(f64, Reading)>) {
    while let Ok((t, r)) = rx.recv() {
        out::out(format_args!("{}", line(t, &r)));
    }
}

/// Run the check until `duration` (s), a stop signal or an I/O error; the I/O must have
/// been started, and the caller stops it afterwards. Returns how it ended.
pub fn run(io: &mut dyn JointIo, period: f64, duration: Option<f64>, rate: f64) -> Stop {
    let (tx, rx) = sync_channel::<(f64, Reading)>(8);
    let printer = std::thread::Builder::new()
        .name("flexjoint-check-print".into())
        .spawn(move || printer(rx));
    let h_ns = (period * 1e9).round() as i64;
    let every = ((1.0 / (rate * period)).round() as u64).max(1);
    let steps = duration.map(|d| (d / period).round() as u64);
    // the output is held at 0 V: the OS sleep alone is precise enough
    let (mut waiter, _) = rt::Waiter::new(rt::Spin::Off, h_ns);
    let t0 = rt::now_ns() + 2 * h_ns;
    let mut k: u64 = 0;
    let mut next_print: u64 = 0;
    let stop = loop {
        let sig = rt::stop_signal();
        if sig != 0 {
            break Stop::Signal(sig);
        }
        if steps.is_some_and(|n| k >= n) {
            break Stop::Completed;
        }
        let deadline = t0 + k as i64 * h_ns;
        let now = match waiter.wait_until(deadline) {
            rt::Wake::At(now) => now,
            rt::Wake::Stopped(sig) => break Stop::Signal(sig),
        };
        // a stall: carry on at the period whose deadline just passed
        k += ((now - deadline) / h_ns) as u64;
        let t = k as f64 * period;
        let r = match io.read(t) {
            Ok(r) => r,
            Err(e) => break Stop::Trip(format!("I/O error at t = {t:.3} s: {e}")),
        };
        if let Err(e) = io.write(0.0) {
            break Stop::Trip(format!("I/O error at t = {t:.3} s: {e}"));
        }
        if let Err(e) = io.heartbeat() {
            break Stop::Trip(format!("I/O error at t = {t:.3} s: {e}"));
        }
        // every `every` periods (a skip after a stall must not skip the readout)
        if k >= next_print {
            let _ = tx.try_send((t, r));
            next_print = k + every;
        }
        k += 1;
    };
    drop(tx);
    if let Ok(p) = printer {
        let _ = p.join();
    }
    stop
}
