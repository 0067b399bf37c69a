//! Quanser HIL hardware through Quanser's HIL C API, loaded at run time (`dlopen` of
//! `libhil.so` on Linux, `LoadLibraryExW` of `hil.dll` on Windows; proprietary, never
//! linked or vendored). Without `--hil-lib` the library is looked for where Quanser's
//! installers put it ([`default_libraries`]).
//!
//! The API subset and the start/stop sequence follow Quanser's own generated
//! controllers: `hil_open` -> `hil_set_card_specific_options` -> `hil_watchdog_clear`
//! -> `hil_set_analog_output_ranges` -> `hil_write_analog(0)` ->
//! `hil_watchdog_set_analog_expiration_state(0)` -> (Q8-series cards:
//! `hil_watchdog_set_digital_expiration_state(tristate)`) ->
//! `hil_set_encoder_quadrature_mode(4X)` -> `hil_set_encoder_counts(0)` ->
//! `hil_watchdog_start`; every period `hil_read_encoder`, `hil_write_analog`,
//! `hil_watchdog_reload`; on every stop `hil_write_analog(0)` (up to
//! [`ZERO_WRITE_ATTEMPTS`] times), then, only once a zero write succeeded,
//! `hil_watchdog_stop` and `hil_close`. If no zero write succeeds the watchdog is left
//! armed and the card open (see [`JointIo::stop`]). The hardware watchdog drives the
//! output to 0 V by itself if the process hangs for longer than the watchdog timeout.
//!
//! C types (Quanser `quanser_types.h`): `t_error` = `int` (negative on failure),
//! `t_card` = opaque pointer, `t_uint32` = `unsigned int`, `t_int32` = `int`,
//! `t_double` = `double`, `t_encoder_quadrature_mode` = C enum (`ENCODER_QUADRATURE_4X = 4`).

use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::mem::ManuallyDrop;
use std::path::PathBuf;

use libloading::Library;

use super::{EncoderSample, IoError, JointIo, Reading, StopReport};

/// `t_card`.
type Card = *mut c_void;
/// `t_error`.
type TError = c_int;

/// `ENCODER_QUADRATURE_4X`.
pub const ENCODER_QUADRATURE_4X: c_uint = 4;

/// `DIGITAL_STATE_TRISTATE` of Quanser's `t_digital_state` enum (LOW 0, HIGH 1, TRISTATE 2).
pub const DIGITAL_STATE_TRISTATE: c_uint = 2;

/// `QERR_HIL_WATCHDOG_CLEAR` (`quanser_errors.h`): the only `hil_watchdog_clear` error
/// Quanser's generated code tolerates at start-up (returned as its negative).
pub const QERR_HIL_WATCHDOG_CLEAR: TError = 599;

/// Zero writes tried at a stop before the output is left to the watchdog.
pub const ZERO_WRITE_ATTEMPTS: u32 = 5;

/// Pause between two zero-write attempts (the whole retry, 8 ms, stays far below any
/// sane watchdog timeout).
pub const ZERO_WRITE_RETRY_PAUSE: std::time::Duration = std::time::Duration::from_millis(2);

type FnOpen = unsafe extern "C" fn(*const c_char, *const c_char, *mut Card) -> TError;
type FnCard = unsafe extern "C" fn(Card) -> TError;
type FnOptions = unsafe extern "C" fn(Card, *const c_char, usize) -> TError;
type FnQuadrature = unsafe extern "C" fn(Card, *const c_uint, c_uint, *const c_uint) -> TError;
type FnSetCounts = unsafe extern "C" fn(Card, *const c_uint, c_uint, *const c_int) -> TError;
type FnReadEncoder = unsafe extern "C" fn(Card, *const c_uint, c_uint, *mut c_int) -> TError;
type FnWriteAnalog = unsafe extern "C" fn(Card, *const c_uint, c_uint, *const f64) -> TError;
type FnRanges = unsafe extern "C" fn(Card, *const c_uint, c_uint, *const f64, *const f64) -> TError;
type FnWdStart = unsafe extern "C" fn(Card, f64) -> TError;
type FnDigitalState = unsafe extern "C" fn(Card, *const c_uint, c_uint, *const c_uint) -> TError;
type FnMessage = unsafe extern "C" fn(*const c_char, TError, *mut c_char, usize) -> TError;

/// The resolved API subset. The function pointers stay valid while `_lib` is loaded.
struct Api {
    open: FnOpen,
    close: FnCard,
    set_card_specific_options: FnOptions,
    set_encoder_quadrature_mode: FnQuadrature,
    set_encoder_counts: FnSetCounts,
    read_encoder: FnReadEncoder,
    write_analog: FnWriteAnalog,
    set_analog_output_ranges: FnRanges,
    watchdog_set_analog_expiration_state: FnWriteAnalog,
    watchdog_start: FnWdStart,
    watchdog_reload: FnCard,
    watchdog_stop: FnCard,
    watchdog_clear: FnCard,
    /// Needed only for cards with digital expiration channels (Q8-series).
    watchdog_set_digital_expiration_state: Option<FnDigitalState>,
    get_error_message: Option<FnMessage>,
    /// Unloaded only after the card was closed: with the card left open (the output
    /// could not be zeroed, the watchdog left armed) the library stays loaded until
    /// the process exits.
    lib: ManuallyDrop<Library>,
}

/// The names of the required symbols (for messages and the docs).
pub const REQUIRED_SYMBOLS: [&str; 13] = [
    "hil_open",
    "hil_close",
    "hil_set_card_specific_options",
    "hil_set_encoder_quadrature_mode",
    "hil_set_encoder_counts",
    "hil_read_encoder",
    "hil_write_analog",
    "hil_set_analog_output_ranges",
    "hil_watchdog_set_analog_expiration_state",
    "hil_watchdog_start",
    "hil_watchdog_reload",
    "hil_watchdog_stop",
    "hil_watchdog_clear",
];

/// The libraries tried, in order, when `--hil-lib` is not given. Linux: `libhil.so`
/// through the loader path (`LD_LIBRARY_PATH`, `/etc/ld.so.conf`: where the HIL SDK's
/// installer registers it). Windows: `hil.dll` through the DLL search order (the
/// folder of the .exe, System32, `PATH`: the Quanser SDK and QUARC installers put
/// their DLLs on the system path), then the `bin` folders under `%QSDK_DIR%` and
/// `%QUARC_DIR%` (the environment variables those installers set).
pub fn default_libraries() -> Vec<PathBuf> {
    #[cfg(windows)]
    {
        let mut v = vec![PathBuf::from("hil.dll")];
        for var in ["QSDK_DIR", "QUARC_DIR"] {
            if let Some(dir) = std::env::var_os(var) {
                let dir = PathBuf::from(dir);
                for sub in ["bin\\win64", "bin"] {
                    v.push(dir.join(sub).join("hil.dll"));
                }
            }
        }
        v
    }
    #[cfg(not(windows))]
    {
        vec![PathBuf::from("libhil.so")]
    }
}

/// Load the first of `candidates` that loads (the last error of each is reported).
fn load_library(candidates: &[PathBuf]) -> Result<(Library, PathBuf), String> {
    let mut tried = Vec::new();
    for path in candidates {
        // SAFETY: loading a shared library runs its initializers; the user names the
        // library (Quanser's libhil.so / hil.dll or a test double implementing the same
        // ABI), or it is the one Quanser's installer put on the system's search path.
        match unsafe { Library::new(path) } {
            Ok(lib) => return Ok((lib, path.clone())),
            Err(e) => tried.push(format!("`{}`: {e}", path.display())),
        }
    }
    Err(format!(
        "cannot load the HIL library ({}) (install Quanser's HIL SDK / QUARC runtime, or pass --hil-lib PATH)",
        tried.join("; ")
    ))
}

impl Api {
    fn load(candidates: &[PathBuf]) -> Result<(Api, PathBuf), String> {
        let (lib, path) = load_library(candidates)?;
        let path = &path;
        macro_rules! sym {
            ($name:literal, $ty:ty) => {{
                // SAFETY: the symbol has this C signature in Quanser's hil.h.
                let s = unsafe { lib.get::<$ty>(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| format!("`{}` has no symbol {}: {e}", path.display(), $name))?;
                *s
            }};
        }
        let api = Api {
            open: sym!("hil_open", FnOpen),
            close: sym!("hil_close", FnCard),
            set_card_specific_options: sym!("hil_set_card_specific_options", FnOptions),
            set_encoder_quadrature_mode: sym!("hil_set_encoder_quadrature_mode", FnQuadrature),
            set_encoder_counts: sym!("hil_set_encoder_counts", FnSetCounts),
            read_encoder: sym!("hil_read_encoder", FnReadEncoder),
            write_analog: sym!("hil_write_analog", FnWriteAnalog),
            set_analog_output_ranges: sym!("hil_set_analog_output_ranges", FnRanges),
            watchdog_set_analog_expiration_state: sym!(
                "hil_watchdog_set_analog_expiration_state",
                FnWriteAnalog
            ),
            watchdog_start: sym!("hil_watchdog_start", FnWdStart),
            watchdog_reload: sym!("hil_watchdog_reload", FnCard),
            watchdog_stop: sym!("hil_watchdog_stop", FnCard),
            watchdog_clear: sym!("hil_watchdog_clear", FnCard),
            // SAFETY: the symbol has this C signature in Quanser's hil.h (t_digital_state
            // is a C enum, passed as unsigned int); optional: checked at start if needed.
            watchdog_set_digital_expiration_state: unsafe {
                lib.get::<FnDigitalState>(b"hil_watchdog_set_digital_expiration_state\0")
            }
            .ok()
            .map(|s| *s),
            // SAFETY: as above (quanser_messages.h); optional: messages fall back to the code.
            get_error_message: unsafe { lib.get::<FnMessage>(b"msg_get_error_messageA\0") }
                .ok()
                .map(|s| *s),
            lib: ManuallyDrop::new(lib),
        };
        Ok((api, path.clone()))
    }
}

/// What the link encoder measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkEncoder {
    /// The link angle `q_l` itself (an encoder between the base and the link).
    #[default]
    Absolute,
    /// The link relative to the motor, `q_l - q_m` (an encoder across the spring, as on
    /// Quanser's flexible-joint modules): the link angle is the motor angle plus it.
    Deflection,
}

/// Options of the HIL backend.
#[derive(Debug, Clone, PartialEq)]
pub struct HilConfig {
    /// The library to load (a bare name goes through the loader path); `None`: the
    /// first of [`default_libraries`] that loads.
    pub lib: Option<PathBuf>,
    /// Card type (`q8_usb`, `q2_usb`, `qube_servo3_usb`, ...).
    pub card_type: String,
    /// Card identifier (`0`).
    pub card_id: String,
    /// `hil_set_card_specific_options` string (may be empty).
    pub card_options: String,
    /// Link encoder channel.
    pub encoder_channel: u32,
    /// Link encoder counts per revolution in 4X quadrature.
    pub encoder_counts: u32,
    /// Negate the link encoder reading (encoder mounted the other way).
    pub encoder_invert: bool,
    /// What the link encoder measures; [`LinkEncoder::Deflection`] needs the motor encoder.
    pub link_encoder: LinkEncoder,
    /// Motor encoder `(channel, counts per revolution at the joint side)`, if wired.
    pub motor_encoder: Option<(u32, u32)>,
    /// Negate the motor encoder reading.
    pub motor_encoder_invert: bool,
    /// Analog output channel driving the amplifier.
    pub analog_channel: u32,
    /// Amplifier scale: command volts per ampere.
    pub volts_per_amp: f64,
    /// Analog output range `(min, max)` (V).
    pub output_range: (f64, f64),
    /// Hardware watchdog timeout (s).
    pub watchdog_timeout: f64,
    /// Digital channels set to go tristate when the watchdog expires (Quanser documents
    /// that on Q8-series cards a 0 V analog expiration state needs the digital outputs
    /// configured to go tristate too); empty for other cards. See
    /// [`default_digital_expiration_channels`].
    pub digital_expiration_channels: Vec<u32>,
}

/// The digital channels a card needs set to tristate on watchdog expiration:
/// `Some(0..8)` for `q8_usb` (8 digital I/O), `Some(0..32)` for `q8` (32 digital I/O),
/// `Some(empty)` for any card whose name does not start with `q8`, `None` (unknown:
/// the user must say, `--digital-expiration-channels`) for other Q8-series names.
pub fn default_digital_expiration_channels(card_type: &str) -> Option<Vec<u32>> {
    match card_type {
        "q8_usb" => Some((0..8).collect()),
        "q8" => Some((0..32).collect()),
        t if t.starts_with("q8") => None,
        _ => Some(Vec::new()),
    }
}

impl HilConfig {
    /// Check the numbers; `max_current` (A) must map inside the output range.
    pub fn validate(&self, max_current: f64) -> Result<(), String> {
        if self.encoder_counts == 0 {
            return Err("--encoder-counts must be > 0 for the HIL backend".into());
        }
        if let Some((ch, c)) = self.motor_encoder {
            if c == 0 {
                return Err("--motor-encoder-counts must be > 0".into());
            }
            if ch == self.encoder_channel {
                return Err("the motor and link encoders must be different channels".into());
            }
        } else if self.link_encoder == LinkEncoder::Deflection {
            return Err(
                "--link-encoder deflection needs --motor-encoder-channel: the link angle is the motor angle plus the deflection"
                    .into(),
            );
        }
        if !(self.volts_per_amp.is_finite() && self.volts_per_amp != 0.0) {
            return Err(format!(
                "--volts-per-amp must be finite and non-zero, got {}",
                self.volts_per_amp
            ));
        }
        let (lo, hi) = self.output_range;
        if !(lo.is_finite() && hi.is_finite() && lo < 0.0 && hi > 0.0) {
            return Err(format!(
                "the output range must contain 0 V and be finite, got [{lo}, {hi}]"
            ));
        }
        let v = max_current * self.volts_per_amp.abs();
        if v > hi || -v < lo {
            return Err(format!(
                "--max-current {max_current} A at {} V/A needs +/-{v} V, outside the output range [{lo}, {hi}] V",
                self.volts_per_amp
            ));
        }
        if !(self.watchdog_timeout.is_finite() && self.watchdog_timeout > 0.0) {
            return Err(format!(
                "--watchdog-timeout must be > 0, got {}",
                self.watchdog_timeout
            ));
        }
        Ok(())
    }
}

/// The HIL backend.
pub struct Hil {
    api: Api,
    /// The library loaded.
    lib_path: PathBuf,
    cfg: HilConfig,
    card: Card,
    watchdog_started: bool,
    /// A stop could not zero the output: the card is left open, the watchdog armed.
    left_to_watchdog: bool,
    /// A reload returned 0: the card's watchdog expired (output at its expiration state).
    watchdog_expired: bool,
    /// The report of the first stop (a stop is done once).
    last_stop: Option<StopReport>,
    channels: [c_uint; 2],
    n_enc: u32,
    counts: [c_int; 2],
}

impl std::fmt::Debug for Hil {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hil")
            .field("cfg", &self.cfg)
            .field("open", &!self.card.is_null())
            .finish_non_exhaustive()
    }
}

impl Hil {
    /// Load the library and resolve the API (no card is opened yet).
    pub fn new(cfg: HilConfig) -> Result<Self, String> {
        let candidates = match &cfg.lib {
            Some(p) => vec![p.clone()],
            None => default_libraries(),
        };
        let (api, lib_path) = Api::load(&candidates)?;
        let (channels, n_enc) = match cfg.motor_encoder {
            Some((m, _)) => ([cfg.encoder_channel, m], 2),
            None => ([cfg.encoder_channel, 0], 1),
        };
        Ok(Hil {
            api,
            lib_path,
            cfg,
            card: std::ptr::null_mut(),
            watchdog_started: false,
            left_to_watchdog: false,
            watchdog_expired: false,
            last_stop: None,
            channels,
            n_enc,
            counts: [0; 2],
        })
    }

    fn error(&self, call: &str, code: TError) -> IoError {
        let mut text = String::new();
        if let Some(f) = self.api.get_error_message {
            let mut buf = [0 as c_char; 512];
            // SAFETY: buffer and its length; a null locale means the default.
            let r = unsafe { f(std::ptr::null(), code, buf.as_mut_ptr(), buf.len()) };
            if r >= 0 {
                buf[buf.len() - 1] = 0;
                // SAFETY: NUL-terminated above.
                text = unsafe { CStr::from_ptr(buf.as_ptr()) }
                    .to_string_lossy()
                    .into_owned();
            }
        }
        if text.is_empty() {
            IoError(format!("{call} failed with error {code}"))
        } else {
            IoError(format!("{call} failed with error {code}: {text}"))
        }
    }

    fn check(&self, call: &str, code: TError) -> Result<TError, IoError> {
        if code < 0 {
            Err(self.error(call, code))
        } else {
            Ok(code)
        }
    }

    fn write_volts(&mut self, v: f64) -> Result<(), IoError> {
        let ch = [self.cfg.analog_channel];
        // SAFETY: open card, one channel, one value.
        let r = unsafe { (self.api.write_analog)(self.card, ch.as_ptr(), 1, &v) };
        self.check("hil_write_analog", r).map(|_| ())
    }

    fn start_sequence(&mut self) -> Result<(), IoError> {
        let ty = CString::new(self.cfg.card_type.as_str())
            .map_err(|_| IoError("card type contains a NUL byte".into()))?;
        let id = CString::new(self.cfg.card_id.as_str())
            .map_err(|_| IoError("card id contains a NUL byte".into()))?;
        let mut card: Card = std::ptr::null_mut();
        // SAFETY: NUL-terminated strings and a valid out pointer.
        let r = unsafe { (self.api.open)(ty.as_ptr(), id.as_ptr(), &mut card) };
        self.check(
            &format!("hil_open({}, {})", self.cfg.card_type, self.cfg.card_id),
            r,
        )?;
        if card.is_null() {
            return Err(IoError("hil_open returned a null card".into()));
        }
        self.card = card;
        let opts = CString::new(self.cfg.card_options.as_str())
            .map_err(|_| IoError("card options contain a NUL byte".into()))?;
        // SAFETY: open card; the size excludes the terminating NUL, as Quanser's code passes it.
        let r = unsafe {
            (self.api.set_card_specific_options)(
                self.card,
                opts.as_ptr(),
                self.cfg.card_options.len(),
            )
        };
        self.check("hil_set_card_specific_options", r)?;
        // SAFETY: open card.
        let r = unsafe { (self.api.watchdog_clear)(self.card) };
        if r < 0 && r != -QERR_HIL_WATCHDOG_CLEAR {
            // As in Quanser's generated code: only "the watchdog cannot be cleared"
            // is tolerated; any other error means the card is not in a known state.
            return Err(self.error("hil_watchdog_clear", r));
        }
        let ao = [self.cfg.analog_channel];
        let (lo, hi) = self.cfg.output_range;
        // SAFETY: open card, one channel, one min and one max.
        let r = unsafe { (self.api.set_analog_output_ranges)(self.card, ao.as_ptr(), 1, &lo, &hi) };
        self.check("hil_set_analog_output_ranges", r)?;
        self.write_volts(0.0)?;
        let zero = 0.0f64;
        // SAFETY: open card, one channel, one value.
        let r = unsafe {
            (self.api.watchdog_set_analog_expiration_state)(self.card, ao.as_ptr(), 1, &zero)
        };
        self.check("hil_watchdog_set_analog_expiration_state", r)?;
        let dch = &self.cfg.digital_expiration_channels;
        if !dch.is_empty() {
            let f = self.api.watchdog_set_digital_expiration_state.ok_or_else(|| {
                IoError(format!(
                    "`{}` has no symbol hil_watchdog_set_digital_expiration_state, needed for the {} card",
                    self.lib_path.display(),
                    self.cfg.card_type
                ))
            })?;
            let states = vec![DIGITAL_STATE_TRISTATE; dch.len()];
            // SAFETY: open card, n channels and n states.
            let r = unsafe {
                f(
                    self.card,
                    dch.as_ptr(),
                    dch.len() as c_uint,
                    states.as_ptr(),
                )
            };
            self.check("hil_watchdog_set_digital_expiration_state", r)?;
        }
        let modes = [ENCODER_QUADRATURE_4X; 2];
        // SAFETY: open card, n_enc channels and modes.
        let r = unsafe {
            (self.api.set_encoder_quadrature_mode)(
                self.card,
                self.channels.as_ptr(),
                self.n_enc,
                modes.as_ptr(),
            )
        };
        self.check("hil_set_encoder_quadrature_mode", r)?;
        let zeros = [0 as c_int; 2];
        // SAFETY: open card, n_enc channels and counts.
        let r = unsafe {
            (self.api.set_encoder_counts)(
                self.card,
                self.channels.as_ptr(),
                self.n_enc,
                zeros.as_ptr(),
            )
        };
        self.check("hil_set_encoder_counts", r)?;
        // SAFETY: open card.
        let r = unsafe { (self.api.watchdog_start)(self.card, self.cfg.watchdog_timeout) };
        self.check("hil_watchdog_start", r)?;
        self.watchdog_started = true;
        Ok(())
    }
}

impl JointIo for Hil {
    fn name(&self) -> String {
        format!("hil {}:{}", self.cfg.card_type, self.cfg.card_id)
    }

    fn start(&mut self) -> Result<(), IoError> {
        if !self.card.is_null() {
            return Err(IoError("the card is already open".into()));
        }
        self.start_sequence()
    }

    fn read(&mut self, _t: f64) -> Result<Reading, IoError> {
        // SAFETY: open card, n_enc channels, a buffer of n_enc counts.
        let r = unsafe {
            (self.api.read_encoder)(
                self.card,
                self.channels.as_ptr(),
                self.n_enc,
                self.counts.as_mut_ptr(),
            )
        };
        self.check("hil_read_encoder", r)?;
        let tau = std::f64::consts::TAU;
        let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
        let link = sign(self.cfg.encoder_invert) * f64::from(self.counts[0]) * tau
            / f64::from(self.cfg.encoder_counts);
        let q_m = self.cfg.motor_encoder.map(|(_, c)| {
            sign(self.cfg.motor_encoder_invert) * f64::from(self.counts[1]) * tau / f64::from(c)
        });
        let y = match (self.cfg.link_encoder, q_m) {
            (LinkEncoder::Deflection, Some(q_m)) => q_m + link,
            // validate() refuses Deflection without a motor encoder
            _ => link,
        };
        Ok(Reading {
            y,
            q_m,
            q_l_true: None,
            link_encoder: Some(EncoderSample {
                channel: self.channels[0],
                counts: i64::from(self.counts[0]),
                rad: link,
            }),
            motor_encoder: q_m.map(|rad| EncoderSample {
                channel: self.channels[1],
                counts: i64::from(self.counts[1]),
                rad,
            }),
        })
    }

    fn write(&mut self, u: f64) -> Result<(), IoError> {
        let (lo, hi) = self.cfg.output_range;
        let v = (u * self.cfg.volts_per_amp).clamp(lo, hi);
        self.write_volts(v)
    }

    fn heartbeat(&mut self) -> Result<(), IoError> {
        // SAFETY: open card.
        let r = unsafe { (self.api.watchdog_reload)(self.card) };
        match self.check("hil_watchdog_reload", r)? {
            0 => Err(self.expired(IoError(
                "the hardware watchdog expired (the loop was late by more than --watchdog-timeout)"
                    .into(),
            ))),
            _ => Ok(()),
        }
    }

    fn stop(&mut self) -> StopReport {
        if let Some(r) = &self.last_stop {
            return r.clone();
        }
        if self.card.is_null() {
            return StopReport {
                zeroed: true,
                ..StopReport::default()
            };
        }
        let mut rep = StopReport::default();
        while rep.zero_attempts < ZERO_WRITE_ATTEMPTS {
            if rep.zero_attempts > 0 {
                std::thread::sleep(ZERO_WRITE_RETRY_PAUSE);
            }
            rep.zero_attempts += 1;
            match self.write_volts(0.0) {
                Ok(()) => {
                    rep.zeroed = true;
                    break;
                }
                Err(e) => rep.zero_failures.push(IoError(format!(
                    "zero write {} of {ZERO_WRITE_ATTEMPTS}: {e}",
                    rep.zero_attempts
                ))),
            }
        }
        if !rep.zeroed && self.watchdog_started {
            // Stopping the watchdog would remove the only thing that will still
            // de-energize the output; what hil_close does to an armed watchdog is not
            // documented, so the card stays open too (runner/README.md, "Safety").
            self.left_to_watchdog = true;
            rep.left_to_watchdog = true;
            rep.watchdog_expired = self.watchdog_expired;
            self.last_stop = Some(rep.clone());
            return rep;
        }
        if self.watchdog_started {
            // SAFETY: open card.
            let r = unsafe { (self.api.watchdog_stop)(self.card) };
            if let Err(e) = self.check("hil_watchdog_stop", r) {
                rep.errors.push(e);
            }
            self.watchdog_started = false;
        }
        // SAFETY: open card; not used afterwards.
        let r = unsafe { (self.api.close)(self.card) };
        if let Err(e) = self.check("hil_close", r) {
            rep.errors.push(e);
        }
        self.card = std::ptr::null_mut();
        self.last_stop = Some(rep.clone());
        rep
    }
}

impl Hil {
    /// Records that the card reported its watchdog expired; returns `e`.
    fn expired(&mut self, e: IoError) -> IoError {
        self.watchdog_expired = true;
        e
    }

    /// Whether a stop left the output to the armed watchdog (card open).
    pub fn left_to_watchdog(&self) -> bool {
        self.left_to_watchdog
    }
}

impl Drop for Hil {
    fn drop(&mut self) {
        // a last line of defence (panics, early returns): the same stop, if no stop
        // ran yet (an explicit stop's report is its caller's to print)
        if self.last_stop.is_none() {
            let rep = self.stop();
            for e in rep.zero_failures.iter().chain(&rep.errors) {
                crate::out::err(format_args!(
                    "flexjoint-run: error while stopping the card: {e}"
                ));
            }
            if rep.left_to_watchdog {
                crate::out::err(format_args!(
                    "flexjoint-run: the output could NOT be zeroed: the watchdog was left armed"
                ));
            }
        }
        if !self.left_to_watchdog {
            // SAFETY: the card is closed (or was never opened): no function pointer
            // into the library is used after this.
            unsafe { ManuallyDrop::drop(&mut self.api.lib) };
        }
    }
}
