//! A test double of Quanser's HIL C API (`libhil.so`), for `flexjoint-run`'s tests.
//!
//! It implements the subset the runner uses (`hil_open`, `hil_close`,
//! `hil_set_card_specific_options`, `hil_set_encoder_quadrature_mode`,
//! `hil_set_encoder_counts`, `hil_read_encoder`, `hil_write_analog`,
//! `hil_set_analog_output_ranges`, `hil_watchdog_set_analog_expiration_state`,
//! `hil_watchdog_start`, `hil_watchdog_reload`, `hil_watchdog_stop`,
//! `hil_watchdog_clear`, `hil_watchdog_set_digital_expiration_state`,
//! `msg_get_error_messageA`) with the C signatures of Quanser's
//! `hil.h`, emulates the flexible joint behind the card with the plant FMU's physics
//! (`flexjoint`), and records every call. Nothing of Quanser's is used or copied.
//!
//! Environment (read at `hil_open`):
//!
//! | variable | meaning | default |
//! |---|---|---|
//! | `MOCK_HIL_RECORD` | file to append one line per call to: `name args -> result` | no record |
//! | `MOCK_HIL_FAIL` | `fn@N[,fn@N+...]`: the N-th call (1-based) of `fn` fails with error -17; `fn@N+`: the N-th and every later call | none |
//! | `MOCK_HIL_FAIL_ZERO` | `once`, `always` or a count K: the first K `hil_write_analog` calls of exactly 0 V after `hil_watchdog_start` fail with -17 (the stop's zero write) | none |
//! | `MOCK_HIL_FAIL_ZERO_UNREAD` | `1`: `MOCK_HIL_FAIL_ZERO` counts only zero writes that do not directly follow a successful `hil_read_encoder` (the wiring check writes 0 V every period right after its read: those pass, the stop's zero write fails) | off |
//! | `MOCK_HIL_DELAY` | `fn@N:US[,...]`: from the N-th call of `fn` on, each call sleeps US microseconds | none |
//! | `MOCK_HIL_STALL` | `fn@N:US[,...]`: only the N-th call of `fn` sleeps US microseconds (a stall) | none |
//! | `MOCK_HIL_CLEAR_RESULT` | what `hil_watchdog_clear` returns when it succeeds otherwise (e.g. -599, "cannot be cleared") | 0 |
//! | `MOCK_HIL_STATE` | file rewritten after every call with the card's hardware state: `open= closed= output_v= watchdog=never/armed/stopped/expired expiration_v= digital_tristate= zero_fail_left=` | no file |
//! | `MOCK_HIL_CLOCK` | `wall` (physics follows the monotonic clock) or `step:DT` (each `hil_read_encoder` advances DT s) | `wall` |
//! | `MOCK_HIL_COUNTS` | link encoder counts per revolution (4X) | 4096 |
//! | `MOCK_HIL_MOTOR_COUNTS` | motor encoder counts per revolution | 4096 |
//! | `MOCK_HIL_LINK_CHANNEL` / `MOCK_HIL_MOTOR_CHANNEL` | encoder channels | 0 / 1 |
//! | `MOCK_HIL_ANALOG_CHANNEL` | the amplifier's analog output | 0 |
//! | `MOCK_HIL_AMPS_PER_VOLT` | amplifier gain (A/V) | 1 |
//! | `MOCK_HIL_LINK_MODE` | `absolute` (the link channel reads `q_l`) or `deflection` (it reads `q_l - q_m`) | `absolute` |
//! | `MOCK_HIL_LINK_BIAS` | `N:RAD`: from the N-th `hil_read_encoder` on, the link reads RAD more (someone pushes the link) | none |
//!
//! The amplifier has the 2DSFJ's 0.94 A current limit. The watchdog expires when
//! `hil_watchdog_reload` comes later than the timeout after the previous reload (or the
//! start): the output goes to the expiration state, the reload returns 0, and further
//! writes fail until `hil_watchdog_clear`.

#![allow(clippy::missing_safety_doc)]

use std::collections::HashMap;
use std::ffi::{CStr, c_char, c_int, c_uint, c_void};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use flexjoint::physics::{Integrator, JointParams, JointState, encoder_count};

/// The error code every injected or detected failure returns.
pub const MOCK_ERROR: c_int = -17;
/// Error returned for a bad card handle.
pub const BAD_CARD: c_int = -18;
/// Error returned by writes after the watchdog expired.
pub const WATCHDOG_EXPIRED: c_int = -19;

const SUBSTEP: f64 = 1e-4;

/// Bytes of the state file (one line, space padded).
const STATE_WIDTH: usize = 512;

static CARD_TAG: u8 = 0;
static STATE: Mutex<Option<Mock>> = Mutex::new(None);

fn card_handle() -> *mut c_void {
    &CARD_TAG as *const u8 as *mut c_void
}

#[derive(Debug, Clone, Copy)]
enum Clock {
    Wall(Instant),
    Step { dt: f64, now: f64 },
}

struct Mock {
    record: Option<File>,
    /// The state file, kept open: rewritten in place (fixed width, no truncation) so
    /// that a write costs microseconds, not a file creation per call.
    state_file: Option<File>,
    fail: Vec<(String, u64, bool)>,
    fail_zero: u64,
    /// `MOCK_HIL_FAIL_ZERO_UNREAD`: a zero write right after a successful read passes.
    fail_zero_unread: bool,
    /// The previous call on the card was a successful `hil_read_encoder`.
    after_read: bool,
    delay: Vec<(String, u64, u64)>,
    stall: Vec<(String, u64, u64)>,
    clear_result: c_int,
    /// The voltage on the analog output (last successful write, or the expiration state).
    output_v: f64,
    watchdog_ever: bool,
    digital_tristate: Vec<u32>,
    calls: HashMap<&'static str, u64>,
    clock: Clock,
    params: JointParams,
    state: JointState,
    t_plant: f64,
    integrator: Integrator,
    current: f64,
    amps_per_volt: f64,
    link_ch: u32,
    motor_ch: u32,
    analog_ch: u32,
    link_counts: u32,
    motor_counts: u32,
    offsets: HashMap<u32, i64>,
    expiration_v: f64,
    watchdog: Option<(f64, f64)>, // (timeout, last reload time)
    expired: bool,
    link_bias: Option<(u64, f64)>,
    bias_now: f64,
    link_deflection: bool,
}

fn env_num<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

impl Mock {
    fn from_env() -> Mock {
        let record = std::env::var_os("MOCK_HIL_RECORD")
            .and_then(|p| OpenOptions::new().create(true).append(true).open(p).ok());
        let fail = std::env::var("MOCK_HIL_FAIL")
            .unwrap_or_default()
            .split(',')
            .filter_map(|s| {
                let (f, n) = s.trim().split_once('@')?;
                let (n, on) = match n.strip_suffix('+') {
                    Some(n) => (n, true),
                    None => (n, false),
                };
                Some((f.to_string(), n.parse().ok()?, on))
            })
            .collect();
        let timed = |var: &str| -> Vec<(String, u64, u64)> {
            std::env::var(var)
                .unwrap_or_default()
                .split(',')
                .filter_map(|s| {
                    let (f, rest) = s.trim().split_once('@')?;
                    let (n, us) = rest.split_once(':')?;
                    Some((f.to_string(), n.parse().ok()?, us.parse().ok()?))
                })
                .collect()
        };
        let fail_zero = match std::env::var("MOCK_HIL_FAIL_ZERO")
            .ok()
            .as_deref()
            .map(str::trim)
        {
            Some("once") => 1,
            Some("always") => u64::MAX,
            Some(n) => n.parse().unwrap_or(0),
            None => 0,
        };
        let clock = match std::env::var("MOCK_HIL_CLOCK").ok().as_deref() {
            Some(s) if s.starts_with("step:") => Clock::Step {
                dt: s[5..].parse().unwrap_or(1e-3),
                now: 0.0,
            },
            _ => Clock::Wall(Instant::now()),
        };
        Mock {
            record,
            state_file: std::env::var_os("MOCK_HIL_STATE").and_then(|p| {
                OpenOptions::new()
                    .create(true)
                    .write(true)
                    .truncate(true)
                    .open(p)
                    .ok()
            }),
            fail,
            fail_zero,
            fail_zero_unread: std::env::var("MOCK_HIL_FAIL_ZERO_UNREAD")
                .is_ok_and(|v| v.trim() == "1"),
            after_read: false,
            delay: timed("MOCK_HIL_DELAY"),
            stall: timed("MOCK_HIL_STALL"),
            clear_result: env_num("MOCK_HIL_CLEAR_RESULT", 0),
            output_v: 0.0,
            watchdog_ever: false,
            digital_tristate: Vec::new(),
            calls: HashMap::new(),
            clock,
            params: JointParams::quanser_2dsfj(),
            state: JointState::default(),
            t_plant: 0.0,
            integrator: Integrator::new(),
            current: 0.0,
            amps_per_volt: env_num("MOCK_HIL_AMPS_PER_VOLT", 1.0),
            link_ch: env_num("MOCK_HIL_LINK_CHANNEL", 0),
            motor_ch: env_num("MOCK_HIL_MOTOR_CHANNEL", 1),
            analog_ch: env_num("MOCK_HIL_ANALOG_CHANNEL", 0),
            link_counts: env_num("MOCK_HIL_COUNTS", 4096),
            motor_counts: env_num("MOCK_HIL_MOTOR_COUNTS", 4096),
            offsets: HashMap::new(),
            expiration_v: 0.0,
            watchdog: None,
            expired: false,
            link_bias: std::env::var("MOCK_HIL_LINK_BIAS").ok().and_then(|s| {
                let (n, r) = s.split_once(':')?;
                Some((n.trim().parse().ok()?, r.trim().parse().ok()?))
            }),
            bias_now: 0.0,
            link_deflection: std::env::var("MOCK_HIL_LINK_MODE")
                .is_ok_and(|m| m.trim() == "deflection"),
        }
    }

    fn now(&self) -> f64 {
        match self.clock {
            Clock::Wall(t0) => t0.elapsed().as_secs_f64(),
            Clock::Step { now, .. } => now,
        }
    }

    fn advance(&mut self) {
        let now = self.now();
        while self.t_plant + SUBSTEP <= now {
            let i = self.params.applied_current(self.current, 0.0);
            self.integrator
                .advance(&mut self.state, &self.params, i, SUBSTEP);
            self.t_plant += SUBSTEP;
        }
    }

    /// Count the call; apply an injected delay; `true` if this call must fail.
    fn enter(&mut self, name: &'static str) -> bool {
        let n = {
            let c = self.calls.entry(name).or_insert(0);
            *c += 1;
            *c
        };
        let mut sleep_us = 0;
        for (f, from, us) in &self.delay {
            if f == name && n >= *from {
                sleep_us = sleep_us.max(*us);
            }
        }
        for (f, at, us) in &self.stall {
            if f == name && n == *at {
                sleep_us = sleep_us.max(*us);
            }
        }
        if sleep_us > 0 {
            std::thread::sleep(Duration::from_micros(sleep_us));
        }
        self.fail
            .iter()
            .any(|(f, at, on)| f == name && (*at == n || (*on && n >= *at)))
    }

    /// Rewrite the state file (if any) with the card's hardware state.
    fn write_state(&self, closed: bool) {
        let Some(f) = &self.state_file else { return };
        let wd = match (self.watchdog, self.expired, self.watchdog_ever) {
            (_, true, _) => "expired",
            (Some(_), false, _) => "armed",
            (None, false, true) => "stopped",
            (None, false, false) => "never",
        };
        let dig = if self.digital_tristate.is_empty() {
            "none".to_string()
        } else {
            join(&self.digital_tristate)
        };
        let line = format!(
            "open={} closed={} output_v={} watchdog={wd} expiration_v={} digital_tristate={dig} zero_fail_left={}\n",
            u8::from(!closed),
            u8::from(closed),
            self.output_v,
            self.expiration_v,
            if self.fail_zero == u64::MAX {
                "always".to_string()
            } else {
                self.fail_zero.to_string()
            }
        );
        // padded to a fixed width with spaces (the readers split on whitespace)
        let mut buf = [b' '; STATE_WIDTH];
        let n = line.len().min(STATE_WIDTH - 1);
        buf[..n].copy_from_slice(&line.as_bytes()[..n]);
        buf[STATE_WIDTH - 1] = b'\n';
        #[cfg(unix)]
        let _ = std::os::unix::fs::FileExt::write_at(f, &buf, 0);
        #[cfg(windows)]
        let _ = std::os::windows::fs::FileExt::seek_write(f, &buf, 0);
    }

    fn log(&mut self, line: &str) {
        if let Some(f) = &mut self.record {
            let _ = f.write_all(format!("{line}\n").as_bytes());
        }
    }

    fn count(&self, ch: u32) -> i64 {
        let (q, c) = if ch == self.link_ch {
            let base = if self.link_deflection {
                self.state.q_m
            } else {
                0.0
            };
            (self.state.q_l - base + self.bias_now, self.link_counts)
        } else if ch == self.motor_ch {
            (self.state.q_m, self.motor_counts)
        } else {
            (0.0, 4096)
        };
        encoder_count(q, c) - self.offsets.get(&ch).copied().unwrap_or(0)
    }

    fn check_watchdog(&mut self) {
        if let Some((timeout, last)) = self.watchdog {
            if !self.expired && self.now() - last > timeout {
                self.expired = true;
                self.advance();
                self.current = self.expiration_v * self.amps_per_volt;
                self.output_v = self.expiration_v;
                self.log(&format!(
                    "watchdog_expired at={:.6} output={}",
                    self.now(),
                    self.expiration_v
                ));
            }
        }
    }
}

/// Run `f` on the mock if the card is the open one; record `line -> result`.
fn with_card(
    card: *mut c_void,
    name: &'static str,
    f: impl FnOnce(&mut Mock) -> (String, c_int),
) -> c_int {
    let mut guard = STATE.lock().unwrap_or_else(|e| e.into_inner());
    let Some(m) = guard.as_mut() else {
        return BAD_CARD;
    };
    if card != card_handle() {
        m.log(&format!("{name} bad_card -> {BAD_CARD}"));
        return BAD_CARD;
    }
    let fail = m.enter(name);
    m.check_watchdog();
    if fail {
        m.after_read = false;
        m.log(&format!("{name} injected_failure -> {MOCK_ERROR}"));
        m.write_state(false);
        return MOCK_ERROR;
    }
    let (args, r) = f(m);
    m.after_read = name == "hil_read_encoder" && r >= 0;
    m.log(&format!("{name} {args} -> {r}"));
    m.write_state(false);
    r
}

unsafe fn slice<'a, T>(p: *const T, n: c_uint) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        // SAFETY: the caller passes n valid elements (the HIL API contract).
        unsafe { std::slice::from_raw_parts(p, n as usize) }
    }
}

fn join<T: std::fmt::Display>(v: &[T]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// `t_error hil_open(const char *card_type, const char *card_identifier, t_card *card)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_open(
    card_type: *const c_char,
    card_identifier: *const c_char,
    card: *mut *mut c_void,
) -> c_int {
    if card_type.is_null() || card_identifier.is_null() || card.is_null() {
        return MOCK_ERROR;
    }
    // SAFETY: NUL-terminated strings (API contract).
    let (ty, id) = unsafe {
        (
            CStr::from_ptr(card_type).to_string_lossy().into_owned(),
            CStr::from_ptr(card_identifier)
                .to_string_lossy()
                .into_owned(),
        )
    };
    let mut guard = STATE.lock().unwrap_or_else(|e| e.into_inner());
    let mut m = Mock::from_env();
    let fail = m.enter("hil_open");
    // an injected failure, or a second open of the one card
    let r = if fail || guard.is_some() {
        MOCK_ERROR
    } else {
        0
    };
    m.log(&format!("hil_open card_type={ty} card_id={id} -> {r}"));
    if r == 0 {
        // SAFETY: valid out pointer.
        unsafe { *card = card_handle() };
        m.write_state(false);
        *guard = Some(m);
    }
    r
}

/// `t_error hil_close(t_card card)`.
#[unsafe(no_mangle)]
pub extern "C" fn hil_close(card: *mut c_void) -> c_int {
    let r = with_card(card, "hil_close", |_| (String::new(), 0));
    if r == 0 {
        let mut guard = STATE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(m) = guard.as_ref() {
            m.write_state(true);
        }
        *guard = None;
    }
    r
}

/// `t_error hil_set_card_specific_options(t_card card, const char *options, size_t options_size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_set_card_specific_options(
    card: *mut c_void,
    options: *const c_char,
    options_size: usize,
) -> c_int {
    let text = if options.is_null() {
        String::new()
    } else {
        // SAFETY: NUL-terminated string (API contract).
        unsafe { CStr::from_ptr(options) }
            .to_string_lossy()
            .into_owned()
    };
    with_card(card, "hil_set_card_specific_options", |_| {
        (format!("options={text:?} size={options_size}"), 0)
    })
}

/// `t_error hil_set_encoder_quadrature_mode(t_card, const t_uint32 *channels, t_uint32 n, const t_encoder_quadrature_mode *modes)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_set_encoder_quadrature_mode(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    modes: *const c_uint,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, md) = unsafe { (slice(channels, n), slice(modes, n)) };
    with_card(card, "hil_set_encoder_quadrature_mode", |_| {
        (format!("ch={} modes={}", join(ch), join(md)), 0)
    })
}

/// `t_error hil_set_encoder_counts(t_card, const t_uint32 *channels, t_uint32 n, const t_int32 *buffer)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_set_encoder_counts(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    buffer: *const c_int,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, counts) = unsafe { (slice(channels, n), slice(buffer, n)) };
    with_card(card, "hil_set_encoder_counts", |m| {
        m.advance();
        for (&c, &v) in ch.iter().zip(counts) {
            m.offsets.insert(c, 0);
            let raw = m.count(c);
            m.offsets.insert(c, raw - i64::from(v));
        }
        (format!("ch={} counts={}", join(ch), join(counts)), 0)
    })
}

/// `t_error hil_read_encoder(t_card, const t_uint32 *channels, t_uint32 n, t_int32 *buffer)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_read_encoder(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    buffer: *mut c_int,
) -> c_int {
    // SAFETY: n channels (API contract).
    let ch = unsafe { slice(channels, n) };
    with_card(card, "hil_read_encoder", |m| {
        if let Clock::Step { dt, now } = m.clock {
            m.clock = Clock::Step { dt, now: now + dt };
        }
        m.advance();
        if let Some((from, rad)) = m.link_bias {
            if m.calls.get("hil_read_encoder").copied().unwrap_or(0) >= from {
                m.bias_now = rad;
            }
        }
        let mut vals = Vec::with_capacity(ch.len());
        for (i, &c) in ch.iter().enumerate() {
            let v = m.count(c) as c_int;
            // SAFETY: n output elements (API contract).
            unsafe { *buffer.add(i) = v };
            vals.push(v);
        }
        (
            format!(
                "ch={} counts={} t={:.6} q_l={:.9}",
                join(ch),
                join(&vals),
                m.now(),
                m.state.q_l
            ),
            0,
        )
    })
}

/// `t_error hil_write_analog(t_card, const t_uint32 *channels, t_uint32 n, const t_double *buffer)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_write_analog(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    buffer: *const f64,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, v) = unsafe { (slice(channels, n), slice(buffer, n)) };
    with_card(card, "hil_write_analog", |m| {
        let args = format!("ch={} v={}", join(ch), join(v));
        if m.expired {
            return (args, WATCHDOG_EXPIRED);
        }
        let after_read = m.after_read;
        if m.watchdog_ever
            && m.fail_zero > 0
            && v.iter().all(|&x| x == 0.0)
            && !(m.fail_zero_unread && after_read)
        {
            if m.fail_zero != u64::MAX {
                m.fail_zero -= 1;
            }
            return (format!("{args} zero_write_failure"), MOCK_ERROR);
        }
        m.advance();
        for (&c, &x) in ch.iter().zip(v) {
            if c == m.analog_ch {
                m.current = x * m.amps_per_volt;
                m.output_v = x;
            }
        }
        (args, 0)
    })
}

/// `t_error hil_set_analog_output_ranges(t_card, const t_uint32 *channels, t_uint32 n, const t_double *minimums, const t_double *maximums)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_set_analog_output_ranges(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    minimums: *const f64,
    maximums: *const f64,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, lo, hi) = unsafe { (slice(channels, n), slice(minimums, n), slice(maximums, n)) };
    with_card(card, "hil_set_analog_output_ranges", |_| {
        (
            format!("ch={} min={} max={}", join(ch), join(lo), join(hi)),
            0,
        )
    })
}

/// `t_error hil_watchdog_set_analog_expiration_state(t_card, const t_uint32 *channels, t_uint32 n, const t_double *voltages)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_watchdog_set_analog_expiration_state(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    voltages: *const f64,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, v) = unsafe { (slice(channels, n), slice(voltages, n)) };
    with_card(card, "hil_watchdog_set_analog_expiration_state", |m| {
        for (&c, &x) in ch.iter().zip(v) {
            if c == m.analog_ch {
                m.expiration_v = x;
            }
        }
        (format!("ch={} v={}", join(ch), join(v)), 0)
    })
}

/// `t_error hil_watchdog_start(t_card card, t_double timeout)`.
#[unsafe(no_mangle)]
pub extern "C" fn hil_watchdog_start(card: *mut c_void, timeout: f64) -> c_int {
    with_card(card, "hil_watchdog_start", |m| {
        m.watchdog = Some((timeout, m.now()));
        m.watchdog_ever = true;
        (format!("timeout={timeout}"), 0)
    })
}

/// `t_error hil_watchdog_reload(t_card card)`: 1 reloaded in time, 0 had expired.
#[unsafe(no_mangle)]
pub extern "C" fn hil_watchdog_reload(card: *mut c_void) -> c_int {
    with_card(card, "hil_watchdog_reload", |m| {
        let r = match m.watchdog {
            None => MOCK_ERROR,
            Some(_) if m.expired => 0,
            Some((timeout, _)) => {
                m.watchdog = Some((timeout, m.now()));
                1
            }
        };
        (String::new(), r)
    })
}

/// `t_error hil_watchdog_stop(t_card card)`.
#[unsafe(no_mangle)]
pub extern "C" fn hil_watchdog_stop(card: *mut c_void) -> c_int {
    with_card(card, "hil_watchdog_stop", |m| {
        m.watchdog = None;
        (String::new(), 0)
    })
}

/// `t_error hil_watchdog_clear(t_card card)`.
#[unsafe(no_mangle)]
pub extern "C" fn hil_watchdog_clear(card: *mut c_void) -> c_int {
    with_card(card, "hil_watchdog_clear", |m| {
        m.expired = false;
        (String::new(), m.clear_result)
    })
}

/// `t_error hil_watchdog_set_digital_expiration_state(t_card, const t_uint32 *channels, t_uint32 n, const t_digital_state *states)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_watchdog_set_digital_expiration_state(
    card: *mut c_void,
    channels: *const c_uint,
    n: c_uint,
    states: *const c_uint,
) -> c_int {
    // SAFETY: n elements each (API contract).
    let (ch, st) = unsafe { (slice(channels, n), slice(states, n)) };
    with_card(card, "hil_watchdog_set_digital_expiration_state", |m| {
        // DIGITAL_STATE_TRISTATE = 2
        m.digital_tristate = ch
            .iter()
            .zip(st)
            .filter(|&(_, &s)| s == 2)
            .map(|(&c, _)| c)
            .collect();
        (format!("ch={} states={}", join(ch), join(st)), 0)
    })
}

/// `t_error msg_get_error_messageA(const char *locale, t_error error_code, char *buffer, size_t length)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msg_get_error_messageA(
    _locale: *const c_char,
    error_code: c_int,
    buffer: *mut c_char,
    length: usize,
) -> c_int {
    if buffer.is_null() || length == 0 {
        return MOCK_ERROR;
    }
    let text = match error_code {
        MOCK_ERROR => "mock HIL: injected failure".to_string(),
        BAD_CARD => "mock HIL: invalid card handle".to_string(),
        WATCHDOG_EXPIRED => "mock HIL: the watchdog has expired".to_string(),
        -599 => "mock HIL: the watchdog cannot be cleared".to_string(),
        c => format!("mock HIL: error {c}"),
    };
    let bytes = text.as_bytes();
    let n = bytes.len().min(length - 1);
    // SAFETY: `length` bytes writable (API contract); n < length.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr() as *const c_char, buffer, n);
        *buffer.add(n) = 0;
    }
    0
}
