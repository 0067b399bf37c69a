//! Linux (x86_64 and aarch64): `CLOCK_MONOTONIC`, absolute-deadline sleeping
//! (`clock_nanosleep(TIMER_ABSTIME)`), `mlockall`, `SCHED_FIFO`, CPU pinning, and the
//! stop signals (SIGINT, SIGTERM, SIGHUP, SIGQUIT; SIGPIPE ignored). Every `unsafe` of
//! the runner's Linux system calls is here.

use std::sync::atomic::{AtomicI32, Ordering};

use super::RtStatus;

/// Nanoseconds on `clock`.
fn clock_ns(clock: libc::clockid_t) -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; both clocks used exist on every Linux the
    // runner supports (CLOCK_THREAD_CPUTIME_ID since 2.6.12).
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Nanoseconds on `CLOCK_MONOTONIC`.
pub fn now_ns() -> i64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// CPU time of the calling thread (ns, `CLOCK_THREAD_CPUTIME_ID`).
pub fn thread_cpu_ns() -> i64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// The OS sleep of [`super::Waiter`]: `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`.
pub struct Sleeper;

impl Sleeper {
    /// The sleeper and what it is, for the start report.
    pub fn new() -> (Sleeper, String) {
        (
            Sleeper,
            "clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)".into(),
        )
    }

    /// Sleep until the absolute `CLOCK_MONOTONIC` time `deadline_ns`. Returns early
    /// (without error) when a signal handler ran, so that the caller sees the stop
    /// flag within one period.
    pub fn sleep_until(&mut self, deadline_ns: i64) {
        let ts = libc::timespec {
            tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
    }
}

/// Lock all current and future pages in memory (no page faults in the loop).
fn lock_memory() -> Result<(), String> {
    // SAFETY: plain system call.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 {
        Ok(())
    } else {
        Err(format!("mlockall: {}", std::io::Error::last_os_error()))
    }
}

/// Switch the calling thread to `SCHED_FIFO` at `priority` (1..=99).
fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 = the calling thread; valid sched_param.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO priority {priority}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// Pin the calling thread to CPU `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    if cpu >= 8 * std::mem::size_of::<libc::cpu_set_t>() {
        return Err(format!("CPU {cpu} is out of range"));
    }
    // SAFETY: cpu_set_t is plain data; `cpu` was checked against its size above.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(format!(
                "pinning to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            ))
        }
    }
}

/// The signals that stop a run (each like SIGTERM: zero the output, stop the watchdog,
/// close, write the log; exit code 128 + the signal number).
pub const STOP_SIGNALS: [libc::c_int; 4] =
    [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT];

/// How the stop requests are named in messages.
pub const STOP_REQUESTS: &str = "SIGINT/SIGTERM/SIGHUP/SIGQUIT";

/// The name of a stop signal (`SIGINT`, ...), or `signal N`.
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGHUP => "SIGHUP".into(),
        libc::SIGQUIT => "SIGQUIT".into(),
        s => format!("signal {s}"),
    }
}

/// How the log's stop line names stop request `sig` (`SIGINT (signal 2)`).
pub fn stop_description(sig: i32) -> String {
    format!("{} (signal {sig})", signal_name(sig))
}

/// The exit code of a run stopped by signal `sig`: 128 + the signal number (129
/// SIGHUP, 130 SIGINT, 131 SIGQUIT, 143 SIGTERM).
pub fn signal_exit_code(sig: i32) -> u8 {
    (128 + sig) as u8
}

/// The first stop signal received, 0 if none.
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    // async-signal-safe: one atomic compare-exchange (the first signal wins, so the
    // exit code names the signal that stopped the run)
    let _ = STOP_SIGNAL.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
}

/// Install the handlers of [`STOP_SIGNALS`] (they only record the signal; the loop
/// polls [`stop_signal`] every period, and `clock_nanosleep` returns early on them),
/// and ignore SIGPIPE: a closed stdout/stderr makes writes fail (dropped, see
/// [`crate::out`]) instead of killing the process before it zeroed the output.
pub fn install_signal_handlers() -> Result<(), String> {
    // SAFETY: setting a signal's disposition to SIG_IGN is always valid.
    if unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) } == libc::SIG_ERR {
        return Err(format!(
            "ignoring SIGPIPE: {}",
            std::io::Error::last_os_error()
        ));
    }
    for sig in STOP_SIGNALS {
        // SAFETY: a zeroed sigaction with a plain handler and an empty mask is valid;
        // the handler is async-signal-safe.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0; // no SA_RESTART: blocking calls return EINTR
            if libc::sigaction(sig, &sa, std::ptr::null_mut()) != 0 {
                return Err(format!(
                    "sigaction({sig}): {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    Ok(())
}

/// The stop signal received so far (one of [`STOP_SIGNALS`]), or 0.
pub fn stop_signal() -> i32 {
    STOP_SIGNAL.load(Ordering::SeqCst)
}

/// The stop sequence has finished (nothing waits for it on Linux: a signal handler
/// returns at once and the process goes on to exit normally).
pub fn stop_finished() {}

/// The Windows test hook `--inject-console-event`: refused here (the tests send real
/// signals with kill).
pub fn inject_console_event(_spec: &str) -> Result<(), String> {
    Err("--inject-console-event is a Windows test hook (send a signal instead)".into())
}

/// Lock memory, try `SCHED_FIFO` at `priority`: every failure is a warning (normal
/// scheduling goes on); each choice made is reported.
pub fn setup(st: &mut RtStatus, priority: i32) {
    match lock_memory() {
        Ok(()) => {
            st.memory_locked = true;
            st.choices
                .push("memory: mlockall(MCL_CURRENT | MCL_FUTURE)".into());
        }
        Err(e) => st
            .warnings
            .push(format!("{e}; page faults may delay the loop")),
    }
    match set_fifo(priority) {
        Ok(()) => {
            st.priority = true;
            st.choices
                .push(format!("scheduling: SCHED_FIFO priority {priority}"));
        }
        Err(e) => st.warnings.push(format!(
            "{e}; running with normal scheduling (needs root or CAP_SYS_NICE / an rtprio limit)"
        )),
    }
}
