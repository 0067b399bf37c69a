//! The one I/O trait of the loop, [`JointIo`], and its backends:
//! [`emulated::Emulated`] (an in-process joint) and [`hil::Hil`] (Quanser HIL,
//! `libhil.so` loaded at run time).

pub mod emulated;
pub mod hil;

/// One sample of the sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The measured link angle `y` (rad), as the encoder reports it.
    pub y: f64,
    /// The motor angle at the joint side (rad), when the backend measures it.
    pub q_m: Option<f64>,
    /// The true link angle (rad), when the backend knows it (emulation only).
    pub q_l_true: Option<f64>,
}

/// An I/O failure; the loop treats it as a safety stop.
#[derive(Debug, Clone, PartialEq)]
pub struct IoError(pub String);

impl std::fmt::Display for IoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for IoError {}

/// The I/O of the loop. Call order: [`start`](JointIo::start) once; then every period
/// [`read`](JointIo::read), [`write`](JointIo::write), [`heartbeat`](JointIo::heartbeat);
/// and [`stop`](JointIo::stop) on every exit path (also after a failed `start`).
pub trait JointIo {
    /// A short name for messages (`emulated`, `hil q8_usb:0`).
    fn name(&self) -> String;

    /// Open and arm the I/O with outputs at zero (HIL: the full start sequence,
    /// ending with the watchdog started with `watchdog_timeout` seconds).
    fn start(&mut self) -> Result<(), IoError>;

    /// Read the sensors at the sample instant `t` (s since the start of the loop;
    /// the emulation advances its joint to `t`, hardware ignores it).
    fn read(&mut self, t: f64) -> Result<Reading, IoError>;

    /// Command the current `u` (A) until the next write.
    fn write(&mut self, u: f64) -> Result<(), IoError>;

    /// Once per period after the write (HIL: reload the watchdog).
    fn heartbeat(&mut self) -> Result<(), IoError>;

    /// Drive the output to zero, stop the watchdog, close. Every step is attempted
    /// even if an earlier one fails; returns the failures. Idempotent.
    fn stop(&mut self) -> Vec<IoError>;
}
