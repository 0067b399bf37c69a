//! `flexjoint-run cosim`: batch co-simulation of the controller FMU against a plant FMU,
//! both loaded natively, one JSON line in and one JSON line out per co-simulation.
//! Either FMU may be FMI 2.0 or FMI 3.0 (by its `fmiVersion`, [`crate::import`]); the
//! calls are named after FMI 2.0 below (FMI 3.0: `fmi3SetFloat64`, `fmi3DoStep`, ...; the
//! times of `fmi2SetupExperiment` go to `fmi3EnterInitializationMode`).
//!
//! # The master loop
//!
//! The same loop as `run_fmpy` of `tests/python/cosim.py` with the studies' closed loop
//! (`tests/python/studies/runs.py::simulate`), call for call, so that every sample is
//! bit-identical to it (tests/python/test_native_master.py asserts it):
//!
//! - the step is a whole number of nanoseconds `h_ns = round(h 1e9)` (refused unless
//!   `h_ns / 1e9` is `h` to 1e-12 relative), `N = round(t_end 1e9 / h_ns)` steps (refused
//!   unless `N h_ns / 1e9` is `t_end` to 1e-9), the communication points are
//!   `t_k = (k h_ns) / 1e9` (the integer product, then one division) and every
//!   `fmi2DoStep` gets the step `h_ns / 1e9`;
//! - `fmi2Instantiate` both (controller, then plant); `fmi2SetupExperiment(0, N h_ns /
//!   1e9)` both; the spec's parameters in the order of the JSON object (Real:
//!   `fmi2SetReal`, Integer: `fmi2SetInteger`, Boolean: `fmi2SetBoolean`);
//!   `fmi2EnterInitializationMode` both; the exchange at `t = 0` (below);
//!   `fmi2ExitInitializationMode` both. The plant's calls come first, up to its `y` at
//!   `t = 0`, then the controller's initialization, then the plant's `u` and its
//!   `fmi2ExitInitializationMode` (the two FMUs share nothing, so the order across them
//!   changes no value); a controller initialization identical to an earlier one in the
//!   same process (same stop time, parameters and inputs at `t = 0`, bit for bit) is
//!   restored from that one's FMU state instead of run again ([`Master`]);
//! - the exchange at `t_k`: `controller.u_m = square_wave(t_k)`, then (Case II)
//!   `plant.d = 0.25 sin(2 t_k) + cos(0.5 t_k) - 1` (the same libm `sin` and `cos` that
//!   Python's `math` calls), then `plant.y -> controller.y`, then `controller.u ->
//!   plant.u`, each a one-value `fmi2GetReal` / `fmi2SetReal`;
//! - every step: the exchange at `t_k`, `fmi2DoStep(t_k, h)` of the controller, then of
//!   the plant, then the logged outputs: one `fmi2GetReal` per FMU for all of its logged
//!   variables (plant first; gets have no side effects, so this reads the same values as
//!   fmpy's one call per variable).
//!
//! `square_wave(t) = amp` if `t mod 10 < 5` else `-amp` (`fmod`, as Python's `%` for
//! `t >= 0`).
//!
//! # The summary numbers
//!
//! As `simulate()` computes them with numpy: `err_k = plant.z[1]_k - controller.y_m_k`,
//! `i_k = clip(plant.u_k, -u_max, u_max)` if the spec's `plant_parameters.u_max > 0`
//! (else `plant.u_k`); `rms = sqrt(sum(x_k^2) / N)` where the sum is numpy's pairwise
//! summation ([`pairwise_sum`]: blocks of at most 128 summed with 8 accumulators, larger
//! arrays split in halves rounded down to a multiple of 8), which makes these numbers
//! bit-identical to numpy's on every machine where numpy uses that order (numpy 2.4 here;
//! the tests require 1e-12 relative); `peak = max |x_k|`; all four are infinite and
//! `stable` is false when any `err` or `plant.u` sample is not finite; `stable` is
//! `peak_err < lost_bound` (default 0.25).
//!
//! # The JSON lines
//!
//! Input, one object per line (blank lines are skipped): `controller`, `plant` (FMU
//! paths), `h`, `t_end` (s), `controller_parameters`, `plant_parameters` (objects, name ->
//! number or boolean), optional `case` (1 or 2, default 1), `amp` (default 0.5), `full`
//! (return the traces `simulate()` returns), `skip` (accepted, unused, as in
//! `simulate()`), `lost_bound` (default 0.25), `id` (any JSON value, echoed) and `traces`
//! (a list of names: `time`, `i_applied` or `controller.NAME` / `plant.NAME` of any Real
//! variable). Output, one object per input line, in input order: `id` (when given),
//! `spec` (the input object without `controller` and `plant`, as `simulate()` echoes
//! it), `status` (`ok`, `refused`: an FMU's `fmi2ExitInitializationMode` failed, i.e. the
//! controller's design checks refused the design; or `failed`: anything else, including
//! a spec that cannot be run, with `reason`), and for `ok` the summary numbers `stable`,
//! `rms_err`, `peak_err`, `rms_u`, `peak_u` and, when asked for, `trace` (name -> array
//! of every sample, `time` being `t_1 .. t_N`). Numbers are written as the shortest
//! decimal that reads back to the same `f64` (so Python's `json` reads them bit-exactly);
//! non-finite numbers as `Infinity`, `-Infinity` and `NaN`, which Python's `json.loads`
//! accepts (strict JSON has no spelling for them).
//!
//! Each FMU file is unpacked once per process; an instance that completed a
//! co-simulation is `fmi2Terminate`d and `fmi2Reset` and reused by the next spec (one
//! whose co-simulation failed is freed and a fresh one instantiated), except the
//! controller's, which stays in step mode with its saved initializations ([`Master`]).
//! Both FMUs are called through their C function pointers ([`crate::import`]).

use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use fmi::fmi2::schema::Causality;
use serde_json::{Map, Value};

use crate::import::{Fmu, Instance, VarType};

/// The square-wave reference of the studies: `amp` for `t mod 10 < 5`, else `-amp`.
#[inline]
pub fn square_wave(t: f64, amp: f64) -> f64 {
    if t % 10.0 < 5.0 { amp } else { -amp }
}

/// The paper's Case II input disturbance `0.25 sin(2t) + cos(0.5t) - 1` (A).
#[inline]
pub fn disturbance_case2(t: f64) -> f64 {
    0.25 * (2.0 * t).sin() + (0.5 * t).cos() - 1.0
}

/// numpy's pairwise summation of `a` (`DOUBLE_pairwise_sum`, used by `np.sum` and
/// `np.mean` of a contiguous float64 array): fewer than 8 values in order from 0; up
/// to 128 with 8 interleaved accumulators combined as `((r0+r1)+(r2+r3))+((r4+r5)+(r6+r7))`
/// and the remainder added in order; more: split at `n/2` rounded down to a multiple of
/// 8 and add the two halves' sums.
pub fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &x in a {
            res += x;
        }
        res
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let end = n - n % 8;
        let mut i = 8;
        while i < end {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[end..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `sqrt(mean(x^2))` as numpy computes it (see [`pairwise_sum`]).
pub fn rms(x: &[f64]) -> f64 {
    let sq: Vec<f64> = x.iter().map(|v| v * v).collect();
    (pairwise_sum(&sq) / x.len() as f64).sqrt()
}

/// `max |x|` (0 for an empty slice).
pub fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// `round(h 1e9)` nanoseconds, refused unless that is `h` to 1e-12 relative.
pub fn step_ns(h: f64) -> Result<i64, String> {
    let ns = (h * 1e9).round_ties_even();
    if !(1.0..9.0e15).contains(&ns) || !isclose(ns / 1e9, h, 1e-12, 0.0) {
        return Err(format!("step {h} is not a whole number of nanoseconds"));
    }
    Ok(ns as i64)
}

/// `round(t_end 1e9 / h_ns)` steps, refused unless that many steps make `t_end`.
pub fn steps(h_ns: i64, t_end: f64) -> Result<u64, String> {
    let n = (t_end * 1e9 / h_ns as f64).round_ties_even();
    if !(1.0..1e15).contains(&n) || !isclose(n * h_ns as f64 / 1e9, t_end, 1e-9, 1e-12) {
        return Err(format!("t_end {t_end} is not a whole number of steps"));
    }
    Ok(n as u64)
}

/// Python's `math.isclose`.
fn isclose(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= (rel * a.abs().max(b.abs())).max(abs)
}

/// A parameter value as JSON gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// A number.
    Number(f64),
    /// An integer (JSON without fraction or exponent).
    Int(i64),
    /// `true` / `false`.
    Bool(bool),
}

/// One co-simulation, as read from a JSON line.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The controller FMU.
    pub controller: PathBuf,
    /// The plant FMU.
    pub plant: PathBuf,
    /// Communication step (s).
    pub h: f64,
    /// End time (s).
    pub t_end: f64,
    /// Controller parameters, in order.
    pub controller_parameters: Vec<(String, ParamValue)>,
    /// Plant parameters, in order.
    pub plant_parameters: Vec<(String, ParamValue)>,
    /// 1 (no disturbance) or 2 (the paper's Case II input disturbance).
    pub case: u8,
    /// Square-wave amplitude (rad).
    pub amp: f64,
    /// `peak_err` at or above this counts as lost (rad).
    pub lost_bound: f64,
    /// The traces to return, by name.
    pub traces: Vec<String>,
}

/// The traces `simulate()` returns with `full`: time, its LOG_FULL names, i_applied.
pub const FULL_TRACES: [&str; 18] = [
    "time",
    "plant.y",
    "plant.z[1]",
    "controller.y_m",
    "plant.u",
    "controller.x_m[1]",
    "controller.x_hat[1]",
    "controller.x_hat[2]",
    "controller.x_hat[3]",
    "controller.x_hat[4]",
    "controller.e_hat[1]",
    "controller.e_hat[2]",
    "controller.e_hat[3]",
    "plant.z[2]",
    "plant.z[3]",
    "plant.z[4]",
    "plant.dz4",
    "i_applied",
];

fn num(obj: &Map<String, Value>, key: &str, default: Option<f64>) -> Result<f64, String> {
    match obj.get(key) {
        None | Some(Value::Null) => default.ok_or_else(|| format!("`{key}` is missing")),
        Some(v) => v
            .as_f64()
            .ok_or_else(|| format!("`{key}` must be a number, got {v}")),
    }
}

fn params(obj: &Map<String, Value>, key: &str) -> Result<Vec<(String, ParamValue)>, String> {
    let Some(v) = obj.get(key) else {
        return Ok(Vec::new());
    };
    let m = v
        .as_object()
        .ok_or_else(|| format!("`{key}` must be an object (name -> value)"))?;
    m.iter()
        .map(|(k, v)| {
            let p = match v {
                Value::Bool(b) => ParamValue::Bool(*b),
                Value::Number(n) => match n.as_i64() {
                    Some(i) => ParamValue::Int(i),
                    None => ParamValue::Number(
                        n.as_f64()
                            .ok_or_else(|| format!("`{key}.{k}`: {n} is out of range"))?,
                    ),
                },
                other => {
                    return Err(format!(
                        "`{key}.{k}` must be a number or boolean, got {other}"
                    ));
                }
            };
            Ok((k.clone(), p))
        })
        .collect()
}

impl Spec {
    /// Read a spec from its JSON object.
    pub fn from_json(obj: &Map<String, Value>) -> Result<Self, String> {
        let path = |key: &str| -> Result<PathBuf, String> {
            obj.get(key)
                .and_then(Value::as_str)
                .map(PathBuf::from)
                .ok_or_else(|| format!("`{key}` (the FMU's path) is missing or not a string"))
        };
        let case = match obj.get("case") {
            None | Some(Value::Null) => 1,
            Some(v) => match v.as_i64() {
                Some(1) => 1,
                Some(2) => 2,
                _ => return Err(format!("`case` must be 1 or 2, got {v}")),
            },
        };
        let traces = match obj.get("traces") {
            None | Some(Value::Null) => {
                if obj.get("full").and_then(Value::as_bool).unwrap_or(false) {
                    FULL_TRACES.iter().map(|s| s.to_string()).collect()
                } else {
                    Vec::new()
                }
            }
            Some(Value::Array(a)) => a
                .iter()
                .map(|v| {
                    v.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| format!("`traces` must be a list of names, got {v}"))
                })
                .collect::<Result<_, _>>()?,
            Some(v) => return Err(format!("`traces` must be a list of names, got {v}")),
        };
        if let Some(v) = obj.get("full") {
            if !v.is_boolean() && !v.is_null() {
                return Err(format!("`full` must be true or false, got {v}"));
            }
        }
        Ok(Spec {
            controller: path("controller")?,
            plant: path("plant")?,
            h: num(obj, "h", None)?,
            t_end: num(obj, "t_end", None)?,
            controller_parameters: params(obj, "controller_parameters")?,
            plant_parameters: params(obj, "plant_parameters")?,
            case,
            amp: num(obj, "amp", Some(0.5))?,
            lost_bound: num(obj, "lost_bound", Some(0.25))?,
            traces,
        })
    }

    /// `plant_parameters.u_max` (0 when absent), as `simulate()` clips with it.
    pub fn u_max(&self) -> f64 {
        self.plant_parameters
            .iter()
            .find(|(k, _)| k == "u_max")
            .map(|(_, v)| match v {
                ParamValue::Number(x) => *x,
                ParamValue::Int(i) => *i as f64,
                ParamValue::Bool(b) => f64::from(u8::from(*b)),
            })
            .unwrap_or(0.0)
    }
}

/// How a co-simulation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// It ran to `t_end`.
    Ok,
    /// An FMU refused its configuration in `fmi2ExitInitializationMode`.
    Refused,
    /// Anything else went wrong (reason given).
    Failed,
}

impl Status {
    /// `ok`, `refused`, `failed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Refused => "refused",
            Status::Failed => "failed",
        }
    }
}

/// The summary numbers of `simulate()` (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Finite and `peak_err < lost_bound`.
    pub stable: bool,
    /// RMS of `z[1] - y_m` (rad).
    pub rms_err: f64,
    /// Peak of `|z[1] - y_m|` (rad).
    pub peak_err: f64,
    /// RMS of the applied (clipped) current (A).
    pub rms_u: f64,
    /// Peak of the applied current (A).
    pub peak_u: f64,
}

impl Summary {
    /// From the logged `z[1]`, `y_m` and `plant.u`.
    pub fn compute(z1: &[f64], y_m: &[f64], u: &[f64], u_max: f64, lost_bound: f64) -> Self {
        let err: Vec<f64> = z1.iter().zip(y_m).map(|(a, b)| a - b).collect();
        let i = applied(u, u_max);
        let finite = err.iter().all(|v| v.is_finite()) && u.iter().all(|v| v.is_finite());
        if !finite {
            return Summary {
                stable: false,
                rms_err: f64::INFINITY,
                peak_err: f64::INFINITY,
                rms_u: f64::INFINITY,
                peak_u: f64::INFINITY,
            };
        }
        let peak_err = peak(&err);
        Summary {
            stable: peak_err < lost_bound,
            rms_err: rms(&err),
            peak_err,
            rms_u: rms(&i),
            peak_u: peak(&i),
        }
    }
}

/// `np.clip(u, -u_max, u_max)` when `u_max > 0`, else `u`.
fn applied(u: &[f64], u_max: f64) -> Vec<f64> {
    if u_max > 0.0 {
        u.iter()
            .map(|&x| {
                if x.is_nan() {
                    x
                } else {
                    x.max(-u_max).min(u_max)
                }
            })
            .collect()
    } else {
        u.to_vec()
    }
}

/// The result of one co-simulation.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// How it ended.
    pub status: Status,
    /// Why it did not complete (empty for `Ok`).
    pub reason: String,
    /// The summary numbers (`Ok` only).
    pub summary: Option<Summary>,
    /// The requested traces, in the order asked for (`Ok` only).
    pub traces: Vec<(String, Vec<f64>)>,
}

impl Outcome {
    fn failed(reason: impl Into<String>) -> Self {
        Outcome {
            status: Status::Failed,
            reason: reason.into(),
            summary: None,
            traces: Vec::new(),
        }
    }
}

/// One FMU file, unpacked once, and its instance waiting for reuse.
struct Loaded {
    fmu: Fmu,
    idle: Option<Instance>,
    /// The idle instance is in step mode (a controller kept for its [`Designed`]
    /// states), not reset.
    stepping: bool,
    /// The controller's saved initializations (FMU states of the idle instance).
    designs: Vec<Designed>,
}

/// How many initialized controller states one instance keeps (least recently used
/// replaced): the studies alternate between a few controller configurations.
pub const MAX_DESIGNS: usize = 8;

/// Everything the master gives the controller before its `fmi2ExitInitializationMode`:
/// the stop time, the parameters in order, and the inputs of the exchange at `t = 0`
/// (numbers compared by their bits).
#[derive(Debug, Clone, PartialEq, Eq)]
struct InitKey {
    stop: u64,
    params: Vec<(String, u8, u64)>,
    u_m0: u64,
    y0: u64,
}

impl InitKey {
    fn new(stop: f64, params: &[(String, ParamValue)], u_m0: f64, y0: f64) -> Self {
        let params = params
            .iter()
            .map(|(k, v)| {
                let (tag, bits) = match v {
                    ParamValue::Number(x) => (0, x.to_bits()),
                    ParamValue::Int(i) => (1, *i as u64),
                    ParamValue::Bool(b) => (2, u64::from(*b)),
                };
                (k.clone(), tag, bits)
            })
            .collect();
        InitKey {
            stop: stop.to_bits(),
            params,
            u_m0: u_m0.to_bits(),
            y0: y0.to_bits(),
        }
    }
}

/// The controller right after `fmi2ExitInitializationMode` for one [`InitKey`]: its
/// FMU state and the `u` it returned in the exchange at `t = 0`.
struct Designed {
    key: InitKey,
    /// Index of the FMU state in the controller instance.
    state: usize,
    u0: f64,
    last_used: u64,
}

/// How often the controller's initialization (the design, in
/// `fmi2ExitInitializationMode`) ran and how often a saved one was restored instead.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InitStats {
    /// Full initializations (setup, parameters, `fmi2ExitInitializationMode`).
    pub initialized: u64,
    /// Restores of a saved initialization (`fmi2SetFMUstate`).
    pub restored: u64,
}

/// The native master: the unpacked FMUs and their reusable instances.
///
/// The controller's initialization is reused: after a completed co-simulation the
/// controller instance stays in step mode together with the FMU states it had right
/// after each `fmi2ExitInitializationMode` (at most [`MAX_DESIGNS`]); a spec whose
/// controller gets the same stop time, the same parameters in the same order and the
/// same inputs at `t = 0` (bit for bit) starts from such a state (`fmi2SetFMUstate`)
/// instead of `fmi2Terminate`, `fmi2Reset` and a new initialization (the design). The
/// controller is deterministic, so this gives every sample bit-identical
/// (tests/python/test_native_master.py, runner/tests/cosim.rs). Only for an FMU whose
/// modelDescription.xml declares `canGetAndSetFMUstate`.
#[derive(Default)]
pub struct Master {
    loaded: HashMap<PathBuf, Loaded>,
    stats: InitStats,
    clock: u64,
    no_init_reuse: bool,
}

impl std::fmt::Debug for Master {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Master")
            .field("fmus", &self.loaded.keys().collect::<Vec<_>>())
            .finish()
    }
}

/// Where a logged channel comes from.
#[derive(Debug, Clone, Copy)]
enum Source {
    Time,
    Applied,
    /// Index into the plant's / controller's logged values.
    Plant(usize),
    Controller(usize),
}

/// One side of the closed loop during a co-simulation.
struct Side {
    slave: Instance,
    log_vrs: Vec<u32>,
}

/// An error of the co-simulation proper: which FMU, which call.
enum RunError {
    Refused(String),
    Failed(String),
}

fn set_param(fmu: &Fmu, slave: &mut Instance, name: &str, v: &ParamValue) -> Result<(), String> {
    let var = fmu
        .var(name)
        .ok_or_else(|| format!("{} has no variable `{name}`", fmu.model_identifier()))?;
    let what = format!("{}.{name}", fmu.model_identifier());
    match (var.ty, v) {
        (VarType::Real, ParamValue::Number(x)) => slave.set_real(var.vr, *x),
        (VarType::Real, ParamValue::Int(i)) => slave.set_real(var.vr, *i as f64),
        (VarType::Integer, ParamValue::Int(i)) => {
            let i = i32::try_from(*i).map_err(|_| format!("{what} = {i}: out of range"))?;
            slave.set_integer(var.vr, i)
        }
        (VarType::Integer, ParamValue::Number(x)) if x.fract() == 0.0 && x.abs() < 2.1e9 => {
            slave.set_integer(var.vr, *x as i32)
        }
        (VarType::Boolean, ParamValue::Bool(b)) => slave.set_boolean(var.vr, *b),
        (ty, v) => Err(format!("{what} is {ty:?}; cannot set it to {v:?}")),
    }
    .map_err(|e| format!("{what}: {e}"))
}

impl Master {
    /// A master with nothing loaded yet.
    pub fn new() -> Self {
        Self::default()
    }

    fn load(&mut self, path: &Path) -> Result<&mut Loaded, String> {
        if !self.loaded.contains_key(path) {
            let fmu = Fmu::open(path)?;
            self.loaded.insert(
                path.to_path_buf(),
                Loaded {
                    fmu,
                    idle: None,
                    stepping: false,
                    designs: Vec::new(),
                },
            );
        }
        Ok(self.loaded.get_mut(path).expect("inserted above"))
    }

    /// A master that initializes the controller for every spec (no saved
    /// initializations; the benchmark's "no reuse" figure).
    pub fn without_init_reuse() -> Self {
        Master {
            no_init_reuse: true,
            ..Self::default()
        }
    }

    /// How often the controller was initialized and how often a saved initialization
    /// was restored, since this master was made.
    pub fn init_stats(&self) -> InitStats {
        self.stats
    }

    /// An instance of `path`: the idle one (with whether it is in step mode, and its
    /// saved initializations), or a fresh one.
    fn take(&mut self, path: &Path, name: &str) -> Result<(Instance, bool, Vec<Designed>), String> {
        let l = self.load(path)?;
        match l.idle.take() {
            Some(s) => Ok((s, l.stepping, std::mem::take(&mut l.designs))),
            None => {
                l.designs.clear();
                Ok((l.fmu.instantiate(name)?, false, Vec::new()))
            }
        }
    }

    /// Give back an instance that completed: terminate and reset it for the next spec
    /// (dropped, i.e. freed, if either call fails), or, with `keep` (a controller with
    /// saved initializations), keep it in step mode with them.
    fn give_back(
        &mut self,
        path: &Path,
        mut s: Instance,
        initialized: bool,
        keep: Option<Vec<Designed>>,
    ) {
        let stepping = keep.is_some();
        let ok = stepping || ((!initialized || s.terminate().is_ok()) && s.reset().is_ok());
        if let (true, Some(l)) = (ok, self.loaded.get_mut(path)) {
            l.idle = Some(s);
            l.stepping = stepping;
            l.designs = keep.unwrap_or_default();
        }
    }

    /// Run one co-simulation.
    pub fn run(&mut self, spec: &Spec) -> Outcome {
        // the FMUs' warnings and errors of this run, for the reason of a refused or
        // failed one
        let messages = crate::import::messages::Capture::start();
        let h_ns = match step_ns(spec.h) {
            Ok(v) => v,
            Err(e) => return Outcome::failed(e),
        };
        let n = match steps(h_ns, spec.t_end) {
            Ok(v) => v,
            Err(e) => return Outcome::failed(e),
        };
        if !spec.amp.is_finite() {
            return Outcome::failed(format!("amp must be finite, got {}", spec.amp));
        }
        let (ctrl, stepping, mut designs) = match self.take(&spec.controller, "controller") {
            Ok(s) => s,
            Err(e) => return Outcome::failed(e),
        };
        let plant = match self.take(&spec.plant, "plant") {
            Ok((s, _, _)) => s,
            Err(e) => {
                let keep = stepping.then_some(designs);
                self.give_back(&spec.controller, ctrl, stepping, keep);
                return Outcome::failed(e);
            }
        };
        let c_fmu = &self.loaded[&spec.controller].fmu;
        let p_fmu = &self.loaded[&spec.plant].fmu;
        let mut ctrl = Side {
            slave: ctrl,
            log_vrs: Vec::new(),
        };
        let mut plant = Side {
            slave: plant,
            log_vrs: Vec::new(),
        };
        self.clock += 1;
        let mut init = ControllerInit {
            stepping,
            designs: &mut designs,
            reuse: c_fmu.can_get_and_set_fmu_state() && !self.no_init_reuse,
            clock: self.clock,
            stats: &mut self.stats,
        };
        let result = run_loop(
            spec, h_ns, n, c_fmu, p_fmu, &mut ctrl, &mut plant, &mut init,
        );
        let reuse = init.reuse;
        match result {
            Ok((summary, traces)) => {
                let keep = reuse.then_some(designs);
                self.give_back(&spec.controller, ctrl.slave, true, keep);
                self.give_back(&spec.plant, plant.slave, true, None);
                Outcome {
                    status: Status::Ok,
                    reason: String::new(),
                    summary: Some(summary),
                    traces,
                }
            }
            Err(e) => {
                // freed (dropped) here: an instance after an error is not reused
                drop(ctrl);
                drop(plant);
                let msgs = messages.take();
                let (status, mut reason) = match e {
                    RunError::Refused(r) => (Status::Refused, r),
                    RunError::Failed(r) => (Status::Failed, r),
                };
                if !msgs.is_empty() {
                    reason.push_str(": ");
                    reason.push_str(&msgs.join("; "));
                }
                Outcome {
                    status,
                    reason,
                    summary: None,
                    traces: Vec::new(),
                }
            }
        }
    }
}

type LoopResult = Result<(Summary, Vec<(String, Vec<f64>)>), RunError>;

/// The controller instance's initialization state for one run (see [`Master`]).
struct ControllerInit<'a> {
    /// The instance is in step mode (kept from the last run), not reset.
    stepping: bool,
    designs: &'a mut Vec<Designed>,
    /// The FMU can get and set its state: initializations are saved and restored.
    reuse: bool,
    clock: u64,
    stats: &'a mut InitStats,
}

/// Initialize the controller for `key`: restore a saved initialization, or run the
/// initialization (after `fmi2Terminate` + `fmi2Reset` of an instance in step mode) and
/// save it. Returns the controller's `u` of the exchange at `t = 0`.
#[allow(clippy::too_many_arguments)]
fn init_controller(
    spec: &Spec,
    stop: f64,
    c_fmu: &Fmu,
    c: &mut Instance,
    init: &mut ControllerInit,
    key: InitKey,
    ports: (u32, u32, u32),
) -> Result<f64, RunError> {
    let (c_um, c_y, c_u) = ports;
    let at = |e: String| RunError::Failed(format!("controller: {e}"));
    if let Some(d) = init.designs.iter_mut().find(|d| d.key == key) {
        c.restore_fmu_state(d.state).map_err(at)?;
        d.last_used = init.clock;
        init.stats.restored += 1;
        return Ok(d.u0);
    }
    if init.stepping {
        c.terminate().map_err(String::from).map_err(at)?;
        c.reset().map_err(String::from).map_err(at)?;
        init.stepping = false;
    }
    c.setup_experiment(0.0, Some(stop))
        .map_err(String::from)
        .map_err(at)?;
    for (k, v) in &spec.controller_parameters {
        set_param(c_fmu, c, k, v).map_err(RunError::Failed)?;
    }
    c.enter_initialization_mode()
        .map_err(String::from)
        .map_err(at)?;
    let (u_m0, y0) = (f64::from_bits(key.u_m0), f64::from_bits(key.y0));
    let fail = |e: String| RunError::Failed(format!("at initialization: {e}"));
    c.set_real(c_um, u_m0)
        .map_err(|e| fail(format!("controller.u_m: {e}")))?;
    c.set_real(c_y, y0)
        .map_err(|e| fail(format!("controller.y: {e}")))?;
    let u0 = c
        .get_real(c_u)
        .map_err(|e| fail(format!("controller.u: {e}")))?;
    c.exit_initialization_mode()
        .map_err(|e| RunError::Refused(format!("controller: {e}")))?;
    init.stepping = true;
    init.stats.initialized += 1;
    if init.reuse {
        // a new slot, or the least recently used one overwritten
        let slot = if init.designs.len() < MAX_DESIGNS {
            None
        } else {
            let i = (0..init.designs.len())
                .min_by_key(|&i| init.designs[i].last_used)
                .expect("MAX_DESIGNS > 0");
            Some(init.designs.swap_remove(i).state)
        };
        let mut slot = slot;
        c.save_fmu_state(&mut slot).map_err(at)?;
        init.designs.push(Designed {
            key,
            state: slot.expect("saved above"),
            u0,
            last_used: init.clock,
        });
    }
    Ok(u0)
}

#[allow(clippy::too_many_arguments)]
fn run_loop(
    spec: &Spec,
    h_ns: i64,
    n: u64,
    c_fmu: &Fmu,
    p_fmu: &Fmu,
    ctrl: &mut Side,
    plant: &mut Side,
    init: &mut ControllerInit,
) -> LoopResult {
    let fail = RunError::Failed;
    let port = |fmu: &Fmu, name: &str, c: Causality| fmu.port(name, c, "variable");
    let c_y = port(c_fmu, "y", Causality::Input).map_err(fail)?;
    let c_um = port(c_fmu, "u_m", Causality::Input).map_err(fail)?;
    let c_u = port(c_fmu, "u", Causality::Output).map_err(fail)?;
    let p_u = port(p_fmu, "u", Causality::Input).map_err(fail)?;
    let p_y = port(p_fmu, "y", Causality::Output).map_err(fail)?;
    let p_d = if spec.case == 2 {
        Some(port(p_fmu, "d", Causality::Input).map_err(fail)?)
    } else {
        None
    };

    // The logged channels: the three the summary needs, then the requested traces.
    let mut sources: Vec<Source> = Vec::new();
    let add = |name: &str, ctrl: &mut Side, plant: &mut Side| -> Result<Source, String> {
        let (side, fmu, var, is_plant) = if let Some(v) = name.strip_prefix("plant.") {
            (plant, p_fmu, v, true)
        } else if let Some(v) = name.strip_prefix("controller.") {
            (ctrl, c_fmu, v, false)
        } else {
            return match name {
                "time" => Ok(Source::Time),
                "i_applied" => Ok(Source::Applied),
                _ => Err(format!(
                    "trace `{name}`: expected time, i_applied, controller.NAME or plant.NAME"
                )),
            };
        };
        let vr = match fmu.var(var) {
            Some(v) if v.ty == VarType::Real => v.vr,
            Some(v) => return Err(format!("trace `{name}`: a {:?} variable, not Real", v.ty)),
            None => {
                return Err(format!(
                    "trace `{name}`: the {} FMU has no such variable",
                    fmu.model_identifier()
                ));
            }
        };
        let i = match side.log_vrs.iter().position(|&x| x == vr) {
            Some(i) => i,
            None => {
                side.log_vrs.push(vr);
                side.log_vrs.len() - 1
            }
        };
        Ok(if is_plant {
            Source::Plant(i)
        } else {
            Source::Controller(i)
        })
    };
    let s_z1 = add("plant.z[1]", ctrl, plant).map_err(fail)?;
    let s_ym = add("controller.y_m", ctrl, plant).map_err(fail)?;
    let s_u = add("plant.u", ctrl, plant).map_err(fail)?;
    for t in &spec.traces {
        sources.push(add(t, ctrl, plant).map_err(fail)?);
    }
    let np = plant.log_vrs.len();
    let nc = ctrl.log_vrs.len();
    let len = n as usize;
    let mut p_cols: Vec<Vec<f64>> = (0..np).map(|_| Vec::with_capacity(len)).collect();
    let mut c_cols: Vec<Vec<f64>> = (0..nc).map(|_| Vec::with_capacity(len)).collect();
    let mut p_buf = vec![0.0; np];
    let mut c_buf = vec![0.0; nc];

    let step = h_ns as f64 / 1e9;
    let stop = (n as i64 * h_ns) as f64 / 1e9;
    let (c, p) = (&mut ctrl.slave, &mut plant.slave);
    let at = |who: &str, e: String| RunError::Failed(format!("{who}: {e}"));
    // The plant's initialization, up to its output at t = 0 (the controller's input).
    p.setup_experiment(0.0, Some(stop))
        .map_err(|e| at("plant", e.into()))?;
    for (k, v) in &spec.plant_parameters {
        set_param(p_fmu, p, k, v).map_err(fail)?;
    }
    p.enter_initialization_mode()
        .map_err(|e| at("plant", e.into()))?;
    let amp = spec.amp;
    let init_fail = |e: String| RunError::Failed(format!("at initialization: {e}"));
    let u_m0 = square_wave(0.0, amp);
    if let Some(d) = p_d {
        p.set_real(d, disturbance_case2(0.0))
            .map_err(|e| init_fail(format!("plant.d: {e}")))?;
    }
    let y0 = p
        .get_real(p_y)
        .map_err(|e| init_fail(format!("plant.y: {e}")))?;
    // The controller's initialization (or a saved one) with the same inputs; the two
    // FMUs share nothing, so the order of their calls does not matter.
    let key = InitKey::new(stop, &spec.controller_parameters, u_m0, y0);
    let u0 = init_controller(spec, stop, c_fmu, c, init, key, (c_um, c_y, c_u))?;
    p.set_real(p_u, u0)
        .map_err(|e| init_fail(format!("plant.u: {e}")))?;
    p.exit_initialization_mode()
        .map_err(|e| RunError::Refused(format!("plant: {e}")))?;

    let exchange = |c: &mut Instance, p: &mut Instance, t: f64| -> Result<(), String> {
        c.set_real(c_um, square_wave(t, amp))
            .map_err(|e| format!("controller.u_m: {e}"))?;
        if let Some(d) = p_d {
            p.set_real(d, disturbance_case2(t))
                .map_err(|e| format!("plant.d: {e}"))?;
        }
        let y = p.get_real(p_y).map_err(|e| format!("plant.y: {e}"))?;
        c.set_real(c_y, y)
            .map_err(|e| format!("controller.y: {e}"))?;
        let u = c.get_real(c_u).map_err(|e| format!("controller.u: {e}"))?;
        p.set_real(p_u, u).map_err(|e| format!("plant.u: {e}"))
    };

    for k in 0..n {
        let t = (k as i64 * h_ns) as f64 / 1e9;
        exchange(c, p, t).map_err(|e| RunError::Failed(format!("at t = {t}: {e}")))?;
        c.do_step(t, step)
            .map_err(|e| RunError::Failed(format!("controller at t = {t}: {e}")))?;
        p.do_step(t, step)
            .map_err(|e| RunError::Failed(format!("plant at t = {t}: {e}")))?;
        p.get_reals(&plant.log_vrs, &mut p_buf)
            .map_err(|e| RunError::Failed(format!("plant at t = {t}: {e}")))?;
        c.get_reals(&ctrl.log_vrs, &mut c_buf)
            .map_err(|e| RunError::Failed(format!("controller at t = {t}: {e}")))?;
        for (col, &v) in p_cols.iter_mut().zip(&p_buf) {
            col.push(v);
        }
        for (col, &v) in c_cols.iter_mut().zip(&c_buf) {
            col.push(v);
        }
    }

    let col = |s: Source| -> &[f64] {
        match s {
            Source::Plant(i) => &p_cols[i],
            Source::Controller(i) => &c_cols[i],
            Source::Time | Source::Applied => &[],
        }
    };
    let u_max = spec.u_max();
    let summary = Summary::compute(col(s_z1), col(s_ym), col(s_u), u_max, spec.lost_bound);
    let traces = spec
        .traces
        .iter()
        .zip(&sources)
        .map(|(name, &s)| {
            let v = match s {
                Source::Time => (1..=n).map(|k| (k as i64 * h_ns) as f64 / 1e9).collect(),
                Source::Applied => applied(col(s_u), u_max),
                s => col(s).to_vec(),
            };
            (name.clone(), v)
        })
        .collect();
    Ok((summary, traces))
}

/// Append `x` as JSON: the shortest decimal that reads back to `x`; `Infinity`,
/// `-Infinity`, `NaN` for the non-finite values (as Python's `json` writes them).
pub fn write_f64(out: &mut String, x: f64) {
    use std::fmt::Write as _;
    if x.is_nan() {
        out.push_str("NaN");
    } else if x.is_infinite() {
        out.push_str(if x > 0.0 { "Infinity" } else { "-Infinity" });
    } else {
        // `{:?}` of an f64 is the shortest representation that round-trips, in
        // scientific notation for very large and small magnitudes: valid JSON.
        let _ = write!(out, "{x:?}");
    }
}

/// The output line of one spec (without the newline).
pub fn output_line(id: Option<&Value>, echo: Option<&Value>, o: &Outcome) -> String {
    let mut s = String::with_capacity(256);
    s.push('{');
    if let Some(id) = id {
        s.push_str("\"id\":");
        s.push_str(&id.to_string());
        s.push(',');
    }
    if let Some(e) = echo {
        s.push_str("\"spec\":");
        s.push_str(&e.to_string());
        s.push(',');
    }
    s.push_str("\"status\":\"");
    s.push_str(o.status.as_str());
    s.push('"');
    if o.status != Status::Ok {
        s.push_str(",\"reason\":");
        s.push_str(&Value::String(o.reason.clone()).to_string());
    }
    if let Some(m) = &o.summary {
        s.push_str(",\"stable\":");
        s.push_str(if m.stable { "true" } else { "false" });
        for (k, v) in [
            ("rms_err", m.rms_err),
            ("peak_err", m.peak_err),
            ("rms_u", m.rms_u),
            ("peak_u", m.peak_u),
        ] {
            s.push_str(",\"");
            s.push_str(k);
            s.push_str("\":");
            write_f64(&mut s, v);
        }
    }
    if !o.traces.is_empty() {
        s.push_str(",\"trace\":{");
        for (i, (name, v)) in o.traces.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            s.push_str(&Value::String(name.clone()).to_string());
            s.push_str(":[");
            for (j, &x) in v.iter().enumerate() {
                if j > 0 {
                    s.push(',');
                }
                write_f64(&mut s, x);
            }
            s.push(']');
        }
        s.push('}');
    }
    s.push('}');
    s
}

/// Counts of a batch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchStats {
    /// Specs read.
    pub specs: u64,
    /// Of which completed (`ok`).
    pub ok: u64,
}

/// Run every spec of `input` (JSON lines) and write one result line per spec to
/// `output`, flushed after each line. A line that is not a JSON object gives a
/// `failed` result (the batch goes on); only I/O errors end it early.
pub fn run_batch(
    master: &mut Master,
    input: impl BufRead,
    mut output: impl Write,
) -> std::io::Result<BatchStats> {
    let mut stats = BatchStats::default();
    for (lineno, line) in input.lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        stats.specs += 1;
        let text = match serde_json::from_str::<Value>(&line) {
            Ok(Value::Object(obj)) => {
                let id = obj.get("id").cloned();
                let mut echo = obj.clone();
                echo.shift_remove("controller");
                echo.shift_remove("plant");
                let echo = Value::Object(echo);
                let outcome = match Spec::from_json(&obj) {
                    Ok(spec) => master.run(&spec),
                    Err(e) => Outcome::failed(format!("bad spec: {e}")),
                };
                if outcome.status == Status::Ok {
                    stats.ok += 1;
                }
                output_line(id.as_ref(), Some(&echo), &outcome)
            }
            Ok(_) => output_line(
                None,
                None,
                &Outcome::failed(format!("line {}: not a JSON object", lineno + 1)),
            ),
            Err(e) => output_line(
                None,
                None,
                &Outcome::failed(format!("line {}: not JSON: {e}", lineno + 1)),
            ),
        };
        output.write_all(text.as_bytes())?;
        output.write_all(b"\n")?;
        output.flush()?;
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_matches_the_recursive_definition() {
        // small cases by hand: n < 8 is a plain left-to-right sum
        assert_eq!(pairwise_sum(&[]), 0.0);
        assert_eq!(pairwise_sum(&[1.0, 2.0, 3.0]), 6.0);
        // ((1e16 + 1) + (1 + 1)) + ((-1e16 + 0) + (0 + 0)) = 2, where the plain
        // left-to-right sum loses every 1 against 1e16 and gives 0
        let a = [1e16, 1.0, 1.0, 1.0, -1e16, 0.0, 0.0, 0.0];
        assert_eq!(pairwise_sum(&a), 2.0);
        let plain: f64 = a.iter().sum();
        assert_eq!(plain, 0.0);
    }

    #[test]
    fn time_base() {
        assert_eq!(step_ns(1e-3), Ok(1_000_000));
        assert!(step_ns(1e-10).is_err());
        assert!(step_ns(0.0).is_err());
        assert!(step_ns(f64::NAN).is_err());
        assert_eq!(steps(1_000_000, 20.0), Ok(20_000));
        assert!(steps(1_000_000, 20.0005).is_err());
    }

    #[test]
    fn json_numbers_round_trip() {
        for x in [0.1, 1.0, -2.5e-300, 1e300, 5e-324, 0.30000000000000004] {
            let mut s = String::new();
            write_f64(&mut s, x);
            let back: f64 = serde_json::from_str(&s).unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{s}");
        }
        let mut s = String::new();
        write_f64(&mut s, f64::NEG_INFINITY);
        assert_eq!(s, "-Infinity");
    }

    #[test]
    fn square_wave_and_disturbance() {
        assert_eq!(square_wave(0.0, 0.5), 0.5);
        assert_eq!(square_wave(4.999, 0.5), 0.5);
        assert_eq!(square_wave(5.0, 0.5), -0.5);
        assert_eq!(square_wave(10.0, 0.5), 0.5);
        assert_eq!(disturbance_case2(0.0), 0.0);
    }
}
