//! Windows (x86_64): deadlines on QueryPerformanceCounter, the OS sleep on a
//! high-resolution waitable timer (`CREATE_WAITABLE_TIMER_HIGH_RESOLUTION`, Windows 10
//! 1803 and later; else `timeBeginPeriod(1)` and a plain waitable timer), the process
//! priority class, the thread's MMCSS task ("Pro Audio", else
//! `THREAD_PRIORITY_TIME_CRITICAL`), a hard working-set minimum (the loop's pages stay
//! resident), and the stop requests: console control events through
//! `SetConsoleCtrlHandler`. Every `unsafe` of the runner's Windows calls is here.
//!
//! **Stop requests.** Ctrl-C, Ctrl-Break, the console window closed, logoff and
//! shutdown each record a stop (the first one wins) and set an event that ends the
//! loop's sleep at once. Windows ends the process when the handler of a close, logoff
//! or shutdown event returns (and after about 5 s in any case), so that handler waits
//! until the stop sequence has run ([`stop_finished`]: output zeroed, watchdog
//! stopped or left armed, log written), at most [`CLOSE_WAIT_MS`].
//!
//! A stop request's number is the control event plus one (0 is "none"); the exit codes
//! are those of the Linux signal each stands for (runner/README.md): Ctrl-C 130
//! (SIGINT), Ctrl-Break 131 (SIGQUIT), console closed 129 (SIGHUP), logoff and
//! shutdown 143 (SIGTERM).

use std::ffi::c_void;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicI32, AtomicPtr, Ordering};

use windows_sys::Win32::Foundation::{CloseHandle, FILETIME, HANDLE, WAIT_OBJECT_0};
use windows_sys::Win32::Media::{TIMERR_NOERROR, timeBeginPeriod, timeEndPeriod};
use windows_sys::Win32::System::Console::{
    CTRL_BREAK_EVENT, CTRL_C_EVENT, CTRL_CLOSE_EVENT, CTRL_LOGOFF_EVENT, CTRL_SHUTDOWN_EVENT,
    SetConsoleCtrlHandler,
};
use windows_sys::Win32::System::Memory::{
    QUOTA_LIMITS_HARDWS_MAX_DISABLE, QUOTA_LIMITS_HARDWS_MIN_ENABLE, SetProcessWorkingSetSizeEx,
};
use windows_sys::Win32::System::Performance::{QueryPerformanceCounter, QueryPerformanceFrequency};
use windows_sys::Win32::System::Threading::{
    AVRT_PRIORITY_CRITICAL, AvSetMmThreadCharacteristicsW, AvSetMmThreadPriority,
    CREATE_WAITABLE_TIMER_HIGH_RESOLUTION, CreateEventW, CreateWaitableTimerExW, GetCurrentProcess,
    GetCurrentThread, GetThreadTimes, HIGH_PRIORITY_CLASS, INFINITE, SetEvent, SetPriorityClass,
    SetThreadAffinityMask, SetThreadPriority, SetWaitableTimer, THREAD_PRIORITY_TIME_CRITICAL,
    TIMER_ALL_ACCESS, WaitForMultipleObjects, WaitForSingleObject,
};

use super::RtStatus;

/// The longest a close, logoff or shutdown handler waits for the stop sequence (ms;
/// Windows ends the process about 5 s after a console close in any case).
pub const CLOSE_WAIT_MS: u32 = 4500;

/// The working-set minimum made hard at start (bytes): the runner, both FMUs and the
/// log buffers stay resident.
pub const WORKING_SET_MIN: usize = 256 << 20;

/// QueryPerformanceFrequency (ticks per second; fixed at boot).
fn qpc_frequency() -> i64 {
    static F: OnceLock<i64> = OnceLock::new();
    *F.get_or_init(|| {
        let mut f = 0i64;
        // SAFETY: valid out pointer; never fails on Windows XP and later.
        unsafe { QueryPerformanceFrequency(&mut f) };
        f.max(1)
    })
}

/// Nanoseconds on QueryPerformanceCounter (monotonic, not adjusted).
pub fn now_ns() -> i64 {
    let mut t = 0i64;
    // SAFETY: valid out pointer; never fails on Windows XP and later.
    unsafe { QueryPerformanceCounter(&mut t) };
    (i128::from(t) * 1_000_000_000 / i128::from(qpc_frequency())) as i64
}

fn filetime_ns(t: &FILETIME) -> i64 {
    (((u64::from(t.dwHighDateTime) << 32) | u64::from(t.dwLowDateTime)) * 100) as i64
}

/// CPU time of the calling thread (ns, kernel + user, `GetThreadTimes`).
pub fn thread_cpu_ns() -> i64 {
    let z = FILETIME {
        dwLowDateTime: 0,
        dwHighDateTime: 0,
    };
    let (mut c, mut e, mut k, mut u) = (z, z, z, z);
    // SAFETY: the pseudo handle of the calling thread; valid out pointers.
    let ok = unsafe { GetThreadTimes(GetCurrentThread(), &mut c, &mut e, &mut k, &mut u) };
    if ok == 0 {
        return 0;
    }
    filetime_ns(&k) + filetime_ns(&u)
}

/// The OS sleep of [`super::Waiter`]: a waitable timer, high-resolution when the
/// system has it, waited on together with the stop event.
pub struct Sleeper {
    timer: HANDLE,
    /// `timeBeginPeriod(1)` is in force (ended on drop).
    period_raised: bool,
}

impl Sleeper {
    /// The sleeper and what it is, for the start report.
    pub fn new() -> (Sleeper, String) {
        // SAFETY: no attributes, no name; the handle is closed on drop.
        let hr = unsafe {
            CreateWaitableTimerExW(
                std::ptr::null(),
                std::ptr::null(),
                CREATE_WAITABLE_TIMER_HIGH_RESOLUTION,
                TIMER_ALL_ACCESS,
            )
        };
        if !hr.is_null() {
            let s = Sleeper {
                timer: hr,
                period_raised: false,
            };
            return (
                s,
                "high-resolution waitable timer (CREATE_WAITABLE_TIMER_HIGH_RESOLUTION) on QueryPerformanceCounter deadlines".into(),
            );
        }
        // SAFETY: plain call; undone by timeEndPeriod(1) on drop.
        let period_raised = unsafe { timeBeginPeriod(1) } == TIMERR_NOERROR;
        // SAFETY: as above, a plain (not high-resolution) timer.
        let timer = unsafe {
            CreateWaitableTimerExW(std::ptr::null(), std::ptr::null(), 0, TIMER_ALL_ACCESS)
        };
        let what = format!(
            "waitable timer with {} (no high-resolution timer: Windows before 10 1803) on QueryPerformanceCounter deadlines{}",
            if period_raised {
                "timeBeginPeriod(1)"
            } else {
                "the default timer resolution (timeBeginPeriod(1) refused)"
            },
            if timer.is_null() {
                "; no timer at all: Sleep(1) steps"
            } else {
                ""
            }
        );
        (
            Sleeper {
                timer,
                period_raised,
            },
            what,
        )
    }

    /// Sleep until `deadline_ns` on [`now_ns`]'s clock, or until a stop request.
    pub fn sleep_until(&mut self, deadline_ns: i64) {
        let rel = deadline_ns - now_ns();
        if rel <= 0 {
            return;
        }
        let stop = STOP_EVENT.load(Ordering::SeqCst);
        if self.timer.is_null() {
            let ms = ((rel + 999_999) / 1_000_000).min(i64::from(u32::MAX - 1)) as u32;
            // SAFETY: a valid event handle (or none, then a plain sleep).
            unsafe {
                if stop.is_null() {
                    windows_sys::Win32::System::Threading::Sleep(ms);
                } else {
                    WaitForSingleObject(stop as HANDLE, ms);
                }
            }
            return;
        }
        // negative: relative, in 100 ns units
        let due = -(rel / 100).max(1);
        // SAFETY: our timer handle; no completion routine.
        let ok = unsafe { SetWaitableTimer(self.timer, &due, 0, None, std::ptr::null(), 0) };
        if ok == 0 {
            return;
        }
        let handles: [HANDLE; 2] = [self.timer, stop as HANDLE];
        let n = if stop.is_null() { 1 } else { 2 };
        // SAFETY: `n` valid handles; wait for any.
        unsafe { WaitForMultipleObjects(n, handles.as_ptr(), 0, INFINITE) };
    }
}

impl Drop for Sleeper {
    fn drop(&mut self) {
        // SAFETY: our own handle, closed once; the period raised by this sleeper.
        unsafe {
            if !self.timer.is_null() {
                CloseHandle(self.timer);
            }
            if self.period_raised {
                timeEndPeriod(1);
            }
        }
    }
}

/// Pin the calling thread to CPU `cpu` (0..64).
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    if cpu >= usize::BITS as usize {
        return Err(format!("CPU {cpu} is out of range"));
    }
    // SAFETY: the pseudo handle of the calling thread.
    let r = unsafe { SetThreadAffinityMask(GetCurrentThread(), 1usize << cpu) };
    if r != 0 {
        Ok(())
    } else {
        Err(format!(
            "pinning to CPU {cpu}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// How the stop requests are named in messages.
pub const STOP_REQUESTS: &str = "Ctrl-C, Ctrl-Break, the console closed, logoff or shutdown";

/// The control event of stop request `id` (`id - 1`).
fn event_of(id: i32) -> u32 {
    (id - 1) as u32
}

/// The name of stop request `id` (`Ctrl-C`, ...).
pub fn signal_name(id: i32) -> String {
    match event_of(id) {
        CTRL_C_EVENT => "Ctrl-C".into(),
        CTRL_BREAK_EVENT => "Ctrl-Break".into(),
        CTRL_CLOSE_EVENT => "console closed".into(),
        CTRL_LOGOFF_EVENT => "logoff".into(),
        CTRL_SHUTDOWN_EVENT => "shutdown".into(),
        e => format!("console event {e}"),
    }
}

/// How the log's stop line names stop request `id` (`Ctrl-C (CTRL_C_EVENT)`).
pub fn stop_description(id: i32) -> String {
    let ev = match event_of(id) {
        CTRL_C_EVENT => "CTRL_C_EVENT",
        CTRL_BREAK_EVENT => "CTRL_BREAK_EVENT",
        CTRL_CLOSE_EVENT => "CTRL_CLOSE_EVENT",
        CTRL_LOGOFF_EVENT => "CTRL_LOGOFF_EVENT",
        CTRL_SHUTDOWN_EVENT => "CTRL_SHUTDOWN_EVENT",
        _ => "console control event",
    };
    format!("{} ({ev})", signal_name(id))
}

/// The exit code of a run stopped by request `id`: that of the Linux signal it stands
/// for (module docs).
pub fn signal_exit_code(id: i32) -> u8 {
    match event_of(id) {
        CTRL_C_EVENT => 130,
        CTRL_BREAK_EVENT => 131,
        CTRL_CLOSE_EVENT => 129,
        _ => 143,
    }
}

/// The first stop request (control event + 1), 0 if none.
static STOP: AtomicI32 = AtomicI32::new(0);
/// Set by the first stop request: ends the loop's sleep (manual reset).
static STOP_EVENT: AtomicPtr<c_void> = AtomicPtr::new(std::ptr::null_mut());
/// Set by [`stop_finished`]: a close/logoff/shutdown handler may return.
static DONE_EVENT: AtomicPtr<c_void> = AtomicPtr::new(std::ptr::null_mut());

/// Record control event `ev` as a stop request and wake the loop; for the events after
/// which Windows ends the process, wait for the stop sequence. Returns whether the
/// event was handled.
fn request_stop(ev: u32) -> bool {
    if !matches!(
        ev,
        CTRL_C_EVENT
            | CTRL_BREAK_EVENT
            | CTRL_CLOSE_EVENT
            | CTRL_LOGOFF_EVENT
            | CTRL_SHUTDOWN_EVENT
    ) {
        return false;
    }
    let _ = STOP.compare_exchange(0, ev as i32 + 1, Ordering::SeqCst, Ordering::SeqCst);
    let stop = STOP_EVENT.load(Ordering::SeqCst);
    if !stop.is_null() {
        // SAFETY: the event handle created by install_signal_handlers, never closed.
        unsafe { SetEvent(stop as HANDLE) };
    }
    if matches!(
        ev,
        CTRL_CLOSE_EVENT | CTRL_LOGOFF_EVENT | CTRL_SHUTDOWN_EVENT
    ) {
        let done = DONE_EVENT.load(Ordering::SeqCst);
        if !done.is_null() {
            // SAFETY: as above.
            let r = unsafe { WaitForSingleObject(done as HANDLE, CLOSE_WAIT_MS) };
            if r == WAIT_OBJECT_0 {
                // the main thread is on its way out with its exit code: let it get there
                // before this return ends the process with Windows' own code
                // SAFETY: plain sleep.
                unsafe { windows_sys::Win32::System::Threading::Sleep(500) };
            }
        }
    }
    true
}

unsafe extern "system" fn on_ctrl(ev: u32) -> windows_sys::core::BOOL {
    // runs on a thread Windows creates for it; never panics (no allocation either)
    i32::from(request_stop(ev))
}

/// Install the console control handler (and re-enable Ctrl-C for this process: a
/// process started with `CREATE_NEW_PROCESS_GROUP` inherits it disabled).
pub fn install_signal_handlers() -> Result<(), String> {
    for slot in [&STOP_EVENT, &DONE_EVENT] {
        if slot.load(Ordering::SeqCst).is_null() {
            // SAFETY: an unnamed manual-reset event, initially unset; kept for the
            // process's lifetime.
            let h = unsafe { CreateEventW(std::ptr::null(), 1, 0, std::ptr::null()) };
            if h.is_null() {
                return Err(format!("CreateEventW: {}", std::io::Error::last_os_error()));
            }
            slot.store(h, Ordering::SeqCst);
        }
    }
    // SAFETY: a null handler with FALSE restores normal Ctrl-C processing; `on_ctrl` is
    // a valid handler for the process's lifetime.
    unsafe {
        SetConsoleCtrlHandler(None, 0);
        if SetConsoleCtrlHandler(Some(on_ctrl), 1) == 0 {
            return Err(format!(
                "SetConsoleCtrlHandler: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// The stop request received so far, or 0.
pub fn stop_signal() -> i32 {
    STOP.load(Ordering::SeqCst)
}

/// The stop sequence has run: a waiting close/logoff/shutdown handler may return.
pub fn stop_finished() {
    let done = DONE_EVENT.load(Ordering::SeqCst);
    if !done.is_null() {
        // SAFETY: the event handle created by install_signal_handlers, never closed.
        unsafe { SetEvent(done as HANDLE) };
    }
}

/// Test hook (`--inject-console-event EVENT@S`, EVENT one of `ctrl-c`, `ctrl-break`,
/// `close`, `logoff`, `shutdown`): deliver the control event S seconds after the call
/// the way Windows delivers it (a console close cannot be sent by another process): on
/// a new thread, and for close/logoff/shutdown the process ended with
/// `STATUS_CONTROL_C_EXIT` once the handler returns, as Windows ends it.
pub fn inject_console_event(spec: &str) -> Result<(), String> {
    let bad = || {
        format!(
            "--inject-console-event `{spec}`: expected EVENT@SECONDS (EVENT: ctrl-c, ctrl-break, close, logoff, shutdown)"
        )
    };
    let (name, secs) = spec.split_once('@').ok_or_else(bad)?;
    let ev = match name {
        "ctrl-c" => CTRL_C_EVENT,
        "ctrl-break" => CTRL_BREAK_EVENT,
        "close" => CTRL_CLOSE_EVENT,
        "logoff" => CTRL_LOGOFF_EVENT,
        "shutdown" => CTRL_SHUTDOWN_EVENT,
        _ => return Err(bad()),
    };
    let delay = secs
        .parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map(std::time::Duration::from_secs_f64)
        .ok_or_else(bad)?;
    std::thread::Builder::new()
        .name("console-event-injector".into())
        .spawn(move || {
            std::thread::sleep(delay);
            // SAFETY: the handler is a plain function; called as Windows would.
            unsafe { on_ctrl(ev) };
            if matches!(
                ev,
                CTRL_CLOSE_EVENT | CTRL_LOGOFF_EVENT | CTRL_SHUTDOWN_EVENT
            ) {
                // SAFETY: what Windows does after such a handler returns.
                unsafe { windows_sys::Win32::System::Threading::ExitProcess(0xC000_013A) };
            }
        })
        .map(|_| ())
        .map_err(|e| format!("--inject-console-event: {e}"))
}

/// Raise the priority (the high priority class, then MMCSS "Pro Audio" at critical
/// priority, else `THREAD_PRIORITY_TIME_CRITICAL`) and make the working-set minimum
/// hard; every failure is a warning, every choice reported. (`_priority`, the Linux
/// `SCHED_FIFO` priority, has no Windows meaning.)
pub fn setup(st: &mut RtStatus, _priority: i32) {
    // SAFETY: the pseudo handles of the current process and thread; plain calls.
    unsafe {
        let proc = GetCurrentProcess();
        if SetProcessWorkingSetSizeEx(
            proc,
            WORKING_SET_MIN,
            WORKING_SET_MIN * 4,
            QUOTA_LIMITS_HARDWS_MIN_ENABLE | QUOTA_LIMITS_HARDWS_MAX_DISABLE,
        ) != 0
        {
            st.memory_locked = true;
            st.choices.push(format!(
                "memory: hard working-set minimum {} MiB (SetProcessWorkingSetSizeEx, QUOTA_LIMITS_HARDWS_MIN_ENABLE): the loop's pages are not trimmed",
                WORKING_SET_MIN >> 20
            ));
        } else {
            st.warnings.push(format!(
                "SetProcessWorkingSetSizeEx: {}; page faults may delay the loop",
                std::io::Error::last_os_error()
            ));
        }
        if SetPriorityClass(proc, HIGH_PRIORITY_CLASS) != 0 {
            st.priority = true;
            st.choices
                .push("process: HIGH_PRIORITY_CLASS (REALTIME_PRIORITY_CLASS is not used: it can starve the input and disk drivers)".into());
        } else {
            st.warnings.push(format!(
                "SetPriorityClass(HIGH_PRIORITY_CLASS): {}",
                std::io::Error::last_os_error()
            ));
        }
        let task: Vec<u16> = "Pro Audio\0".encode_utf16().collect();
        let mut index = 0u32;
        let h = AvSetMmThreadCharacteristicsW(task.as_ptr(), &mut index);
        if !h.is_null() && AvSetMmThreadPriority(h, AVRT_PRIORITY_CRITICAL) != 0 {
            st.priority = true;
            st.choices.push(
                "thread: MMCSS task \"Pro Audio\", AVRT_PRIORITY_CRITICAL (the multimedia class scheduler's real-time range)"
                    .into(),
            );
        } else {
            let why = std::io::Error::last_os_error();
            if SetThreadPriority(GetCurrentThread(), THREAD_PRIORITY_TIME_CRITICAL) != 0 {
                st.priority = true;
                st.choices.push(format!(
                    "thread: THREAD_PRIORITY_TIME_CRITICAL (MMCSS refused: {why})"
                ));
            } else {
                st.warnings.push(format!(
                    "MMCSS ({why}) and SetThreadPriority(THREAD_PRIORITY_TIME_CRITICAL) ({}) refused: normal thread priority",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
}
