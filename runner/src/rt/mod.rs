//! Real-time plumbing: the monotonic clock, waiting for absolute deadlines (the OS
//! sleep to a margin before the deadline, then a spin on the clock: [`Waiter`]),
//! memory locking, scheduling priority, CPU pinning and the stop requests (signals on
//! Linux, console control events on Windows).
//!
//! The system calls of each OS are in one module, all `unsafe` at that edge:
//! [`linux`] (`clock_nanosleep`, `mlockall`, `SCHED_FIFO`, POSIX signals) and
//! `windows` (QueryPerformanceCounter, the high-resolution waitable timer,
//! `timeBeginPeriod`, priority classes and MMCSS, the working-set minimum,
//! `SetConsoleCtrlHandler`). Both offer the same functions, re-exported here:
//! `now_ns`, `thread_cpu_ns`, `Sleeper`, `pin_to_cpu`,
//! `install_signal_handlers`, `stop_signal`, `signal_name`, `signal_exit_code`,
//! `stop_description`, `stop_finished`, `STOP_REQUESTS`, and the test hook
//! `inject_console_event`.

#[cfg(target_os = "linux")]
pub mod linux;
#[cfg(target_os = "linux")]
use linux as os;

#[cfg(windows)]
pub mod windows;
#[cfg(windows)]
use windows as os;

mod wait;

pub use os::{
    STOP_REQUESTS, Sleeper, inject_console_event, install_signal_handlers, now_ns, pin_to_cpu,
    signal_exit_code, signal_name, stop_description, stop_finished, stop_signal, thread_cpu_ns,
};
pub use wait::{Spin, SpinReport, Waiter, Wake};

/// Whether standard error is a terminal (the live status line goes there).
pub fn stderr_is_tty() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}

/// What [`setup_realtime`] achieved, for the start report.
#[derive(Debug, Clone, Default)]
pub struct RtStatus {
    /// The memory is locked (Linux `mlockall`; Windows a hard working-set minimum).
    pub memory_locked: bool,
    /// A raised priority is in force (Linux `SCHED_FIFO`; Windows the priority class,
    /// thread priority or MMCSS).
    pub priority: bool,
    /// The CPU the thread is pinned to.
    pub cpu: Option<usize>,
    /// Every choice made (printed once, before the loop).
    pub choices: Vec<String>,
    /// Warnings (printed once, before the loop).
    pub warnings: Vec<String>,
}

/// Lock memory and raise the priority (`priority` is the `SCHED_FIFO` priority on
/// Linux; Windows uses its own classes), pin to `cpu`: every failure is a warning
/// (normal scheduling goes on), except an explicit `--cpu` that cannot be applied,
/// which is an error.
pub fn setup_realtime(priority: i32, cpu: Option<usize>) -> Result<RtStatus, String> {
    let mut st = RtStatus::default();
    os::setup(&mut st, priority);
    if let Some(c) = cpu {
        pin_to_cpu(c)?;
        st.cpu = Some(c);
        st.choices.push(format!("CPU: pinned to CPU {c}"));
    }
    Ok(st)
}
