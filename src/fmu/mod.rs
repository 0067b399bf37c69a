//! The controller FMU model core `UdeSmcController`: gets and sets values, runs the
//! design at `fmi2ExitInitializationMode`, and steps the runtime controller at its
//! sample instants. Everything FMI-generic is in the `fmi-layer` crate.
//!
//! # Timing
//!
//! A digital controller with period `sample_period`: samples fall at
//! `t_start + k T_s`. `u` changes only at sample instants and is held between them.
//! Predictor form: at a sample instant that has not been processed yet (a *pending*
//! sample), reading `u` computes `u_k` from the estimate and the *current* `u_m`,
//! never from the current `y`. `fmi2DoStep(t, h)` runs every sample in `[t, t + h)`
//! with the inputs held: latch `u_k`, then update the observer with `y` and `u_k`.
//! A sample at `t + h` stays pending for the next communication point.
//!
//! Tunable parameters (`k`, `u_min`, `u_max`) set in step mode act from the next sample
//! on (a pending sample included), after the checks of [`Model::check_reals`]; the others
//! are fixed (they need a new design).
//!
//! A sample that would leave a controller state non-finite, or compute a non-finite `u`,
//! fails `fmi2DoStep` (`fmi2Error`, the reason logged) with the instance put back to its
//! state at the step's communication point.
//!
//! A communication point within `max(1e-4 T_s, 16 eps |t|)` of a sample instant counts as
//! that instant, and `fmi2DoStep`'s communication point must be within the same distance
//! of the controller's time: the layer's one rule for both FMUs ([`fmi_layer::time`],
//! with the period `T_s`; the rationale is there). It absorbs a host's round-off, both
//! the drift of `t += h` accumulated over long runs (about 2e-5 T_s after 1e6 steps of
//! 1 ms from 0) and the coarse spacing of doubles at large start times (one unit of
//! roundoff of `t` exceeds 1e-9 s above 2^22 s).

pub mod designs;
mod params;
mod recent;
mod variables;

use std::path::Path;
use std::sync::Arc;

use fmi_layer::bytes::{self, Reader};
use fmi_layer::{Log, Model, ModelDescription};

pub use params::Params;
pub use variables::{Slot, Table, int_vr, table};

use crate::config::Config;
use crate::design::{self, MAX_M, MAX_P};
use crate::runtime::{Controller, MAX_AUG, SampleFailure};

/// The `modelIdentifier`.
pub const MODEL_IDENTIFIER: &str = "UdeSmcController";

/// Name of the configuration file inside the FMU's `resources/`.
pub const CONFIG_FILE: &str = "config.toml";

/// The most samples one `fmi2DoStep` runs (about 1 s of work at 100 ns a sample, 2.8 h of
/// controller time at 1 kHz); a longer step is refused with `fmi2Error`, the instance
/// untouched, so that every call returns in bounded time.
pub const MAX_SAMPLES_PER_STEP: f64 = 1e7;

/// The variable table an FMU built from `config` serves; `Err` when the configuration
/// does not resolve or its design fails a check (then no FMU must be built).
pub fn description(config: &Config) -> Result<ModelDescription, String> {
    let params = Params::from_config(config)?;
    design::design(&params.spec()?).map_err(|e| e.to_string())?;
    Ok(table(&params, config.y_unit.as_deref(), config.u_unit.as_deref()).description)
}

/// The controller FMU instance.
#[derive(Debug, Clone)]
pub struct ControllerFmu {
    table: Arc<Table>,
    params: Params,
    ctrl: Option<Box<Controller>>,
    /// The design `ctrl` came from (with it: `Some` once designed), for the check of a
    /// tunable `k` ([`design::Design::retuned`]).
    design: Option<Arc<design::Design>>,
    y: [f64; MAX_P],
    u_m: [f64; MAX_M],
    held_u: [f64; MAX_M],
    t_start: f64,
    time: f64,
    /// The index `k` of the next sample not run yet (at `t_start + k T_s`): an integer,
    /// kept as `f64` (exact below 2^53; [`Model::deserialize`] refuses more) because it is
    /// only ever used in times.
    next_sample: f64,
}

/// A Real variable's key ([`Model::real_key`]): the variable's kind in the low 8 bits,
/// for the inputs and the output also its index above them.
mod key {
    pub const Y: u32 = 0;
    pub const UM: u32 = 1;
    pub const U: u32 = 2;
    /// A parameter that must be > 0 (`k`, `sample_period`, `observer_bandwidth`).
    pub const POSITIVE: u32 = 3;
    /// Any other variable.
    pub const OTHER: u32 = 4;
    pub const KIND: u32 = 0xff;
    pub const SHIFT: u32 = 8;
}

impl ControllerFmu {
    /// A fresh instance for a configuration.
    pub fn from_config(cfg: &Config) -> Result<Self, String> {
        let params = Params::from_config(cfg)?;
        let table = Arc::new(table(&params, cfg.y_unit.as_deref(), cfg.u_unit.as_deref()));
        Ok(ControllerFmu {
            table,
            params,
            ctrl: None,
            design: None,
            y: [0.0; MAX_P],
            u_m: [0.0; MAX_M],
            held_u: [0.0; MAX_M],
            t_start: 0.0,
            time: 0.0,
            next_sample: 0.0,
        })
    }

    /// The parameters as currently set.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The runtime controller, after `fmi2ExitInitializationMode`.
    pub fn controller(&self) -> Option<&Controller> {
        self.ctrl.as_deref()
    }

    fn sample_time(&self, k: f64) -> f64 {
        self.t_start + k * self.params.sample_period
    }

    /// How close to a sample instant (or to the controller's time) a time of magnitude
    /// `t` must be to count as that instant: [`fmi_layer::time_tolerance`] with the
    /// period `T_s` (the start time's magnitude included).
    /// Computed as [`fmi_layer::time_tolerance`] is, with [`larger`] for its `f64::max`
    /// (bit-identical: `1e-4 T_s > 0`, and `16 eps |t|` is never NaN, never -0, the times
    /// being finite or infinite); the unit tests compare the two.
    #[inline]
    fn tolerance(&self, t: f64) -> f64 {
        let t = larger(t.abs(), self.t_start.abs());
        larger(
            fmi_layer::time::PERIOD_FRACTION * self.params.sample_period,
            fmi_layer::time::ROUNDOFF * t,
        )
    }

    fn pending(&self) -> bool {
        (self.sample_time(self.next_sample) - self.time).abs() <= self.tolerance(self.time)
    }

    /// The control output now: at a pending sample, `u_k` for the current `u_m`; else the held value.
    #[inline]
    fn u_now(&self, k: usize) -> f64 {
        match &self.ctrl {
            Some(c) if self.pending() => c.control_u(&self.u_m[..self.params.m], k),
            _ => self.held_u[k],
        }
    }

    /// [`Model::get_real`], out of line: [`Model::get_real_at`]'s path for the variables
    /// other than `u`, `y`, `u_m` (keeps the cycle's path in `fmi2GetReal` short).
    #[inline(never)]
    fn get_real_other(&self, vr: u32) -> f64 {
        self.get_real(vr)
    }

    /// [`Model::get_real`] of a variable other than `u`, `y`, `u_m`.
    #[inline(never)]
    fn get_other(&self, slot: Slot) -> f64 {
        let p = &self.params;
        let c = self.ctrl.as_deref();
        match slot {
            Slot::Y(l) => self.y[l],
            Slot::Um(k) => self.u_m[k],
            Slot::U(k) => self.u_now(k),
            Slot::XHat(i) => c.map_or(p.x_hat_0[i], |c| c.x_hat()[i]),
            Slot::EHat(k, j) => c.map_or(0.0, |c| c.e_hat(k, j + 1)),
            Slot::Sigma(k) => c.map_or(0.0, |c| c.sigma()[k]),
            Slot::Xm(i) => c.map_or(0.0, |c| c.state.x_m[i]),
            Slot::Ym(l) => c.map_or(0.0, |c| c.y_m()[l]),
            Slot::A(i, j) => p.a[i * p.n + j],
            Slot::B(i, k) => p.b[i * p.m + k],
            Slot::C(l, j) => p.c[l * p.n + j],
            Slot::Am(i, j) => p.a_m[i * p.n + j],
            Slot::Bm(i, k) => p.b_m[i * p.m + k],
            Slot::K(k) => p.k[k],
            Slot::Bandwidth => p.bandwidth,
            Slot::SamplePeriod => p.sample_period,
            Slot::UMin(k) => p.u_min[k],
            Slot::UMax(k) => p.u_max[k],
            Slot::XHat0(i) => p.x_hat_0[i],
        }
    }

    /// [`Model::set_real`] of a variable other than `y`, `u_m`.
    #[inline(never)]
    fn set_other(&mut self, slot: Slot, value: f64) {
        // tunable parameters once designed: the runtime gains follow (next sample)
        if let Some(c) = self.ctrl.as_deref_mut() {
            match slot {
                Slot::K(k) => c.set_sliding_gain(k, value),
                Slot::UMin(k) => c.set_saturation(k, value, c.gains.u_max[k]),
                Slot::UMax(k) => c.set_saturation(k, c.gains.u_min[k], value),
                _ => {}
            }
        }
        let p = &mut self.params;
        let (n, m) = (p.n, p.m);
        match slot {
            Slot::Y(l) => self.y[l] = value,
            Slot::Um(k) => self.u_m[k] = value,
            Slot::A(i, j) => set_in(&mut p.a, i * n + j, value),
            Slot::B(i, k) => set_in(&mut p.b, i * m + k, value),
            Slot::C(l, j) => set_in(&mut p.c, l * n + j, value),
            Slot::Am(i, j) => set_in(&mut p.a_m, i * n + j, value),
            Slot::Bm(i, k) => set_in(&mut p.b_m, i * m + k, value),
            Slot::K(k) => p.k[k] = value,
            Slot::Bandwidth => p.bandwidth = value,
            Slot::SamplePeriod => p.sample_period = value,
            Slot::UMin(k) => p.u_min[k] = value,
            Slot::UMax(k) => p.u_max[k] = value,
            Slot::XHat0(i) => p.x_hat_0[i] = value,
            // outputs are refused by the layer before this is reached
            Slot::U(_)
            | Slot::XHat(_)
            | Slot::EHat(..)
            | Slot::Sigma(_)
            | Slot::Xm(_)
            | Slot::Ym(_) => {}
        }
    }

    /// [`Model::check_reals`] for a call that sets `u_min`/`u_max` (`limits`) or `k` (`gains`).
    #[cold]
    fn check_tunables(
        &self,
        vr: &[u32],
        values: &[f64],
        limits: bool,
        gains: bool,
    ) -> Result<(), String> {
        let m = self.params.m;
        let (mut lo, mut hi) = ([0.0; MAX_M], [0.0; MAX_M]);
        lo[..m].copy_from_slice(&self.params.u_min);
        hi[..m].copy_from_slice(&self.params.u_max);
        for (&r, &v) in vr.iter().zip(values) {
            match self.table.slots.get(r as usize) {
                Some(Slot::UMin(k)) => lo[*k] = v,
                Some(Slot::UMax(k)) => hi[*k] = v,
                _ => {}
            }
        }
        if limits {
            if let Some(k) = (0..m).find(|&k| lo[k] >= hi[k]) {
                return Err(format!(
                    "u_min[{}] = {} must be below u_max[{}] = {} (set both in one call to move the range)",
                    k + 1,
                    lo[k],
                    k + 1,
                    hi[k]
                ));
            }
        }
        if gains {
            let mut p = self.params.clone();
            for (&r, &v) in vr.iter().zip(values) {
                if let Some(Slot::K(k)) = self.table.slots.get(r as usize) {
                    p.k[*k] = v;
                }
            }
            // the parameters other than the tunables are those of the design in force
            let spec = p.spec()?;
            // (the design in force retuned: only what depends on k; before the first
            // design, the design of these parameters, kept for fmi*ExitInitializationMode)
            match &self.design {
                Some(d) => designs::retuned_of(d, &p, &spec).map(drop),
                None => designs::design_of(&p, &spec).map(drop),
            }
            .map_err(|e| format!("the design refuses k = {:?}: {e}", p.k))?;
        }
        Ok(())
    }
}

/// Why a value `<= 0` is refused for a parameter that must be positive.
#[cold]
#[inline(never)]
fn not_positive(slot: Slot, value: f64) -> String {
    let name = match slot {
        Slot::K(k) => format!("k[{}]", k + 1),
        Slot::SamplePeriod => "sample_period".to_string(),
        _ => "observer_bandwidth".to_string(),
    };
    format!("{name} must be > 0, got {value}")
}

/// The larger of two times or tolerances, none of them NaN (the layer refuses non-finite
/// times and step sizes, and `sample_period` is finite and > 0), none -0: then `f64::max`,
/// without its NaN handling (one instruction instead of six on x86-64).
#[inline]
fn larger(a: f64, b: f64) -> f64 {
    debug_assert!(!a.is_nan() && !b.is_nan());
    if a > b { a } else { b }
}

#[cold]
#[inline(never)]
fn time_mismatch(t: f64, time: f64) -> String {
    format!(
        "currentCommunicationPoint {t} does not match the controller time {time} (the controller steps continuously in time)"
    )
}

#[cold]
#[inline(never)]
fn not_designed() -> String {
    "the controller has not been designed (fmi2ExitInitializationMode not run)".into()
}

#[cold]
#[inline(never)]
fn too_many_samples(t: f64, h: f64, samples: f64, ts: f64) -> String {
    format!(
        "the step [{t}, {t} + {h}) spans {samples:e} samples of {ts} s, more than the \
         {MAX_SAMPLES_PER_STEP:e} one fmi2DoStep runs; split it into shorter steps"
    )
}

/// The message of a refused sample at `ts_k` in a step from `t`.
#[cold]
#[inline(never)]
fn sample_failed(e: SampleFailure, ts_k: f64, t: f64) -> String {
    let why = match e {
        SampleFailure::Control { index, value } => format!(
            "the controller diverged: u[{}] computed as {value} at the sample t = {ts_k}",
            index + 1
        ),
        SampleFailure::State(e) => format!("{e}; at the sample t = {ts_k}"),
    };
    format!(
        "{why}; the controller is back at its state of t = {t} (set a saved FMU state or reset the instance to continue)"
    )
}

fn set_in(v: &mut [f64], i: usize, value: f64) {
    v[i] = value;
}

/// The controller's one clock, `sample`: it ticks at every sample instant
/// `t_start + k T_s` (interval `sample_period`); an activation runs exactly one sample.
pub const SAMPLE_CLOCK: fmi_layer::ClockSpec = fmi_layer::ClockSpec {
    name: "sample",
    description: "controller sample clock: one activation runs one sample (latch u_k from u_m, then update the observer with y and u_k)",
    interval_parameter: "sample_period",
};

impl Model for ControllerFmu {
    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;
    const CLOCKS: &'static [fmi_layer::ClockSpec] = &[SAMPLE_CLOCK];

    fn instantiate(resources: Option<&Path>, log: &dyn Log) -> Result<Self, String> {
        // A resources folder that was given must hold the configuration: the built-in
        // one is used only when the host gave no fmuResourceLocation at all.
        let text = match resources.map(|r| r.join(CONFIG_FILE)) {
            Some(path) => std::fs::read_to_string(&path).map_err(|e| {
                format!(
                    "cannot read the configuration {} ({e}); the FMU's resources folder must hold {CONFIG_FILE}",
                    path.display()
                )
            })?,
            None => {
                log.warning(&format!(
                    "no {CONFIG_FILE} in the resources (no resource location); using the built-in quanser-2dsfj configuration"
                ));
                include_str!("../../configs/quanser-2dsfj.toml").to_string()
            }
        };
        // A fresh instance is a deterministic function of the configuration's text: it is
        // parsed, checked and its variable table (with the GUID) built once per process
        // for each of the last few texts, and cloned for every instantiation after the
        // first (a master that instantiates the same FMU many times, a host's refused
        // instantiation with a wrong GUID, a fuzzer's).
        static INSTANCES: recent::Recent<Result<ControllerFmu, String>> = recent::Recent::new(4);
        INSTANCES.get_or_compute(text.as_bytes().to_vec(), || {
            Self::from_config(&Config::from_toml_str(&text)?)
        })
    }

    fn description(&self) -> &ModelDescription {
        &self.table.description
    }

    #[inline]
    fn get_real(&self, vr: u32) -> f64 {
        // the inputs and the output first: the control cycle reads and writes only these
        match self.table.slots.get(vr as usize) {
            Some(Slot::U(k)) => self.u_now(*k),
            Some(Slot::Y(l)) => self.y[*l],
            Some(Slot::Um(k)) => self.u_m[*k],
            Some(&slot) => self.get_other(slot),
            None => f64::NAN,
        }
    }

    fn real_key(&self, vr: u32) -> u32 {
        let (kind, index) = match self.table.slots.get(vr as usize) {
            Some(&Slot::Y(l)) => (key::Y, l),
            Some(&Slot::Um(k)) => (key::UM, k),
            Some(&Slot::U(k)) => (key::U, k),
            Some(Slot::K(_) | Slot::SamplePeriod | Slot::Bandwidth) => (key::POSITIVE, 0),
            _ => (key::OTHER, 0),
        };
        // indices are < MAX_M, MAX_P
        kind | ((index as u32) << key::SHIFT)
    }

    /// The tunable parameters that [`Model::check_reals`] checks.
    fn real_in_check_reals(&self, vr: u32) -> bool {
        matches!(
            self.table.slots.get(vr as usize),
            Some(Slot::K(_) | Slot::UMin(_) | Slot::UMax(_))
        )
    }

    #[inline]
    fn get_real_at(&self, key: u32, vr: u32) -> f64 {
        let i = (key >> key::SHIFT) as usize;
        match key & key::KIND {
            key::U if i < self.params.m => self.u_now(i),
            key::Y => self.y[i % MAX_P],
            key::UM => self.u_m[i % MAX_M],
            _ => self.get_real_other(vr),
        }
    }

    #[inline]
    fn check_real_at(&self, key: u32, vr: u32, value: f64) -> Result<(), String> {
        if key & key::KIND == key::POSITIVE && value <= 0.0 {
            return self.check_real(vr, value);
        }
        Ok(())
    }

    #[inline]
    fn set_real_at(&mut self, key: u32, vr: u32, value: f64) {
        let i = (key >> key::SHIFT) as usize;
        match key & key::KIND {
            key::Y => self.y[i % MAX_P] = value,
            key::UM => self.u_m[i % MAX_M] = value,
            _ => self.set_real(vr, value),
        }
    }

    #[inline]
    fn check_real(&self, vr: u32, value: f64) -> Result<(), String> {
        // the layer has already refused non-finite values; these must also be > 0
        match self.table.slots.get(vr as usize) {
            Some(&slot @ (Slot::K(_) | Slot::SamplePeriod | Slot::Bandwidth)) if value <= 0.0 => {
                Err(not_positive(slot, value))
            }
            _ => Ok(()),
        }
    }

    /// The tunable parameters `k`, `u_min`, `u_max` once designed (StepComplete):
    /// `u_min < u_max` with the values of this call, and a new `k` must pass the whole
    /// design again (the sampled-data closed loop depends on it). Before the design these
    /// are checked at `fmi2ExitInitializationMode`, so values may come in any order.
    /// Allocation-free unless the call sets `k` (inputs go through here every step).
    fn check_reals(&self, vr: &[u32], values: &[f64]) -> Result<(), String> {
        if self.ctrl.is_none() {
            return Ok(());
        }
        // the common case (inputs only) in one pass that looks at nothing else
        let (mut limits, mut gains) = (false, false);
        for &r in vr {
            match self.table.slots.get(r as usize) {
                Some(Slot::UMin(_) | Slot::UMax(_)) => limits = true,
                Some(Slot::K(_)) => gains = true,
                _ => {}
            }
        }
        if !(limits || gains) {
            return Ok(());
        }
        self.check_tunables(vr, values, limits, gains)
    }

    #[inline]
    fn set_real(&mut self, vr: u32, value: f64) {
        // the inputs first: the control cycle sets only these
        match self.table.slots.get(vr as usize) {
            Some(Slot::Y(l)) => self.y[*l] = value,
            Some(Slot::Um(k)) => self.u_m[*k] = value,
            Some(&slot) => self.set_other(slot, value),
            None => {}
        }
    }

    fn get_integer(&self, vr: u32) -> i32 {
        match vr {
            int_vr::FILTER_ORDER => self.params.filter_order,
            int_vr::OBSERVER_DESIGN => self.params.observer_design,
            _ => 0,
        }
    }

    fn check_integer(&self, vr: u32, value: i32) -> Result<(), String> {
        match vr {
            int_vr::FILTER_ORDER if !(0..=design::MAX_R as i32).contains(&value) => Err(format!(
                "filter_order must be 0..={}, got {value}",
                design::MAX_R
            )),
            int_vr::OBSERVER_DESIGN if !(0..=2).contains(&value) => {
                Err(format!("observer_design must be 0, 1 or 2, got {value}"))
            }
            _ => Ok(()),
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) {
        match vr {
            int_vr::FILTER_ORDER => self.params.filter_order = value,
            int_vr::OBSERVER_DESIGN => self.params.observer_design = value,
            _ => {}
        }
    }

    fn enter_initialization(
        &mut self,
        start_time: f64,
        _stop_time: Option<f64>,
    ) -> Result<(), String> {
        self.t_start = start_time;
        self.time = start_time;
        self.next_sample = 0.0;
        Ok(())
    }

    fn exit_initialization(&mut self, log: &dyn Log) -> Result<(), String> {
        let spec = self.params.spec()?;
        let d = designs::design_of(&self.params, &spec)?;
        // the report is rendered only when it reaches the host (rendering it costs more
        // than a design taken from the cache)
        if log.enabled("logDesign") {
            log.info("logDesign", &design::report::render(&d));
        }
        self.ctrl = Some(Box::new(Controller::new(&d)));
        self.design = Some(d);
        self.held_u = [0.0; MAX_M];
        self.next_sample = 0.0;
        self.time = self.t_start;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _log: &dyn Log) -> Result<(), String> {
        let ts = self.params.sample_period;
        if !(t.is_finite() && h.is_finite()) {
            return Err(time_mismatch(t, self.time));
        }
        let tol = self.tolerance(larger(t.abs(), (t + h).abs()));
        if (t - self.time).abs() > tol {
            return Err(time_mismatch(t, self.time));
        }
        let Some(ctrl) = self.ctrl.as_deref_mut() else {
            return Err(not_designed());
        };
        let end = t + h;
        // The samples this step would run: bounded, so that one call returns in bounded time
        // (h = 1e300, or a sample period of 5e-324, would otherwise loop for ever). Counted
        // before anything changes: a refused step leaves the instance as it was.
        let first = self.t_start + self.next_sample * ts;
        // ceil(q) samples; ceil(q) > MAX exactly when q > MAX (MAX is an integer)
        let q = (end - tol - first) / ts;
        if q.is_nan() || q > MAX_SAMPLES_PER_STEP {
            return Err(too_many_samples(t, h, q.ceil(), ts));
        }
        let (m, p) = (self.params.m, self.params.p);
        // The last good state, for a failure after the first sample: a failing sample
        // itself changes nothing (`Controller::sample`), so a step of one sample needs no
        // copy; before the first sample of a step that will run a second one (the loop's
        // own test for it, evaluated ahead), the state is saved.
        let (held0, next0) = (self.held_u, self.next_sample);
        let mut state0 = None;
        loop {
            let ts_k = self.t_start + self.next_sample * ts;
            if ts_k >= end - tol {
                break;
            }
            if self.next_sample == next0 && self.t_start + (self.next_sample + 1.0) * ts < end - tol
            {
                state0 = Some(ctrl.state);
            }
            match ctrl.sample(&self.y[..p], &self.u_m[..m]) {
                Ok(u) => self.held_u = u,
                Err(e) => {
                    if let Some(s) = state0 {
                        ctrl.state = s;
                    }
                    self.held_u = held0;
                    self.next_sample = next0;
                    return Err(sample_failed(e, ts_k, t));
                }
            }
            self.next_sample += 1.0;
        }
        self.time = end;
        Ok(())
    }

    /// One tick of the clock `sample` (FMI 3.0 Scheduled Execution, or Co-Simulation event
    /// mode): exactly one sample, the same arithmetic in the same order as one sample of
    /// [`Model::do_step`] (latch `u_k` from the current `u_m`, then update the observer with
    /// `y` and `u_k`), so a run of activations is bit-identical to a run of steps.
    /// `time` must be the next sample instant `t_start + k T_s` (within the tolerance of
    /// the timing rules above); a diverging sample leaves the instance as it was.
    fn activate_clock(&mut self, clock: u32, time: f64, _log: &dyn Log) -> Result<(), String> {
        if clock != 0 {
            return Err(format!(
                "the controller has one clock (sample), not #{clock}"
            ));
        }
        let ts_k = self.sample_time(self.next_sample);
        if (time - ts_k).abs() > self.tolerance(ts_k) {
            return Err(format!(
                "activation time {time} is not the next tick of the clock sample: that is \
                 t = {ts_k} (t_start + {} T_s; one activation per sample, in order)",
                self.next_sample
            ));
        }
        let Some(ctrl) = self.ctrl.as_deref_mut() else {
            return Err(
                "the controller has not been designed (fmi3ExitInitializationMode not run)".into(),
            );
        };
        let (m, p) = (self.params.m, self.params.p);
        let state0 = ctrl.state;
        let (u, raw) = ctrl.control(&self.u_m[..m]);
        let failure = match (0..m).find(|&k| !raw[k].is_finite()) {
            Some(k) => Some(format!(
                "the controller diverged: u[{}] computed as {} at the sample t = {ts_k}",
                k + 1,
                raw[k]
            )),
            None => ctrl
                .update(&self.y[..p], &u[..m], &self.u_m[..m])
                .err()
                .map(|e| format!("{e}; at the sample t = {ts_k}")),
        };
        if let Some(why) = failure {
            ctrl.state = state0;
            return Err(format!(
                "{why}; the controller is back at its state before this sample (fmi3SetFMUState or fmi3Reset to continue)"
            ));
        }
        self.held_u = u;
        self.next_sample += 1.0;
        self.time = time;
        Ok(())
    }

    fn next_clock_tick(&self, clock: u32) -> Option<f64> {
        (clock == 0 && self.ctrl.is_some()).then(|| self.sample_time(self.next_sample))
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn serialize(&self, out: &mut Vec<u8>) {
        self.params.serialize(out);
        bytes::put_f64s(out, &self.y[..self.params.p]);
        bytes::put_f64s(out, &self.u_m[..self.params.m]);
        bytes::put_f64s(out, &self.held_u[..self.params.m]);
        bytes::put_f64(out, self.t_start);
        bytes::put_f64(out, self.time);
        // an integer below 2^53 (deserialize refuses more): exact
        bytes::put_u64(out, self.next_sample as u64);
        match &self.ctrl {
            None => bytes::put_bool(out, false),
            Some(c) => {
                bytes::put_bool(out, true);
                bytes::put_f64s(out, &c.state.w);
                bytes::put_f64s(out, &c.state.z_hat);
                bytes::put_f64s(out, &c.state.x_m);
            }
        }
    }

    fn deserialize(&self, data: &[u8]) -> Result<Self, String> {
        let mut r = Reader::new(data);
        let mut out = self.clone();
        out.params = self.params.deserialize(&mut r)?;
        let (m, p) = (out.params.m, out.params.p);
        let fill = |dst: &mut [f64], v: Vec<f64>, what: &str| -> Result<(), String> {
            if v.len() != dst.len() {
                return Err(format!(
                    "serialized {what} has {} entries, expected {}",
                    v.len(),
                    dst.len()
                ));
            }
            dst.copy_from_slice(&v);
            Ok(())
        };
        fill(&mut out.y[..p], r.f64s("y")?, "y")?;
        fill(&mut out.u_m[..m], r.f64s("u_m")?, "u_m")?;
        fill(&mut out.held_u[..m], r.f64s("held u")?, "held u")?;
        out.t_start = r.f64("t_start")?;
        out.time = r.f64("time")?;
        let next_sample = r.u64("next sample")?;
        if next_sample > 1 << f64::MANTISSA_DIGITS {
            return Err(format!(
                "serialized next sample index {next_sample} exceeds 2^53 (no run gets there)"
            ));
        }
        out.next_sample = next_sample as f64;
        (out.ctrl, out.design) = if r.bool("designed")? {
            // the gains are a deterministic function of the parameters: design again
            let spec = out.params.spec()?;
            let d = designs::design_of(&out.params, &spec)
                .map_err(|e| format!("serialized parameters no longer design: {e}"))?;
            let mut c = Controller::new(&d);
            let mut w = [0.0; MAX_AUG];
            fill(&mut w, r.f64s("w_hat")?, "w_hat")?;
            c.state.w = w;
            fill(&mut c.state.z_hat, r.f64s("z_hat")?, "z_hat")?;
            fill(&mut c.state.x_m, r.f64s("x_m")?, "x_m")?;
            (Some(Box::new(c)), Some(d))
        } else {
            (None, None)
        };
        r.finish()?;
        // a state no run reaches: the layer refuses non-finite inputs and parameters, and
        // a sample that would leave the controller non-finite (found by controller3_state:
        // such blobs were accepted and their outputs read NaN with fmi3OK, once through
        // the controller's state, once through `x_hat_0`, which is the output `x_hat`
        // before the design)
        let non_finite = {
            let q = &out.params;
            let params = [
                &q.a, &q.b, &q.c, &q.a_m, &q.b_m, &q.k, &q.u_min, &q.u_max, &q.x_hat_0,
            ]
            .into_iter()
            .flatten()
            .chain([&q.bandwidth, &q.sample_period]);
            let times = [out.t_start, out.time];
            let ctrl_values = out
                .ctrl
                .as_deref()
                .into_iter()
                .flat_map(|c| c.state.w.iter().chain(&c.state.z_hat).chain(&c.state.x_m));
            out.y[..p]
                .iter()
                .chain(&out.u_m[..m])
                .chain(&out.held_u[..m])
                .chain(params)
                .chain(&times)
                .chain(ctrl_values)
                .find(|v| !v.is_finite())
                .copied()
        };
        if let Some(v) = non_finite {
            return Err(format!("serialized state holds the non-finite value {v}"));
        }
        // and its outputs: finite stored values whose outputs overflow (`x_hat`, `sigma`
        // of values near 1e308; found by controller3_state) are no state a run reaches
        // either, and the layer would return them with OK
        let outputs = out.table.description.variables.iter();
        if let Some((name, x)) = outputs
            .filter(|v| v.causality == fmi_layer::Causality::Output)
            .map(|v| (&v.name, out.get_real(v.value_reference)))
            .find(|(_, x)| !x.is_finite())
        {
            return Err(format!(
                "serialized state gives the non-finite output {name} = {x}"
            ));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Quiet;

    impl Log for Quiet {
        fn info(&self, _: &str, _: &str) {}
        fn warning(&self, _: &str) {}
    }

    /// A second instantiation of one configuration text shares the first one's table
    /// (cloned from the cache, not parsed and built again); another text gets its own; a
    /// refused text is refused again with the same message.
    #[test]
    fn instantiation_builds_each_configuration_once() {
        let dir = std::env::temp_dir().join(format!("udesmc-instances-{}", std::process::id()));
        let (one, two, bad) = (dir.join("one"), dir.join("two"), dir.join("bad"));
        let text = include_str!("../../configs/quanser-2dsfj.toml");
        for (d, t) in [
            (&one, text.to_string()),
            (&two, format!("{text}\n# another text\n")),
            (&bad, "sample_period = -1\n".to_string()),
        ] {
            std::fs::create_dir_all(d).unwrap();
            std::fs::write(d.join(CONFIG_FILE), t).unwrap();
        }
        let a = ControllerFmu::instantiate(Some(&one), &Quiet).unwrap();
        let b = ControllerFmu::instantiate(Some(&one), &Quiet).unwrap();
        let c = ControllerFmu::instantiate(Some(&two), &Quiet).unwrap();
        assert!(Arc::ptr_eq(&a.table, &b.table));
        assert!(!Arc::ptr_eq(&a.table, &c.table));
        assert_eq!(state_bytes(&a), state_bytes(&b));
        let e1 = ControllerFmu::instantiate(Some(&bad), &Quiet)
            .err()
            .unwrap();
        let e2 = ControllerFmu::instantiate(Some(&bad), &Quiet)
            .err()
            .unwrap();
        assert_eq!(e1, e2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn state_bytes(fmu: &ControllerFmu) -> Vec<u8> {
        let mut out = Vec::new();
        fmu.serialize(&mut out);
        out
    }

    /// A serialized state of finite values whose outputs overflow is refused (found by
    /// controller3_state: `x_hat` and `sigma` of stored values near 1e308 read -inf with
    /// fmi3OK).
    #[test]
    fn a_state_with_a_non_finite_output_is_refused() {
        let mut base = ControllerFmu::from_config(&Config::default_quanser()).unwrap();
        base.exit_initialization(&Quiet).unwrap();
        let outputs: Vec<u32> = base
            .table
            .description
            .variables
            .iter()
            .filter(|v| v.causality == fmi_layer::Causality::Output)
            .map(|v| v.value_reference)
            .collect();
        let mut found = 0;
        for big in [1e300, 1e306, 1e308, -1e308, f64::MAX] {
            for which in 0..2 {
                let mut f = base.clone();
                let c = f.ctrl.as_deref_mut().unwrap();
                if which == 0 {
                    c.state.w.fill(big);
                } else {
                    c.state.z_hat.fill(big);
                }
                if outputs.iter().all(|&vr| f.get_real(vr).is_finite()) {
                    continue;
                }
                found += 1;
                let e = base.deserialize(&state_bytes(&f)).err();
                assert!(
                    e.as_deref()
                        .is_some_and(|e| e.contains("non-finite output")),
                    "{big} in {which}: {e:?}"
                );
            }
        }
        assert!(found > 0, "no overflowing state was built");
    }

    /// A serialized state with a non-finite parameter (NaN, +-inf in any parameter
    /// vector or scalar) is refused, designed or not: before the design `x_hat_0` is the
    /// output `x_hat` (found by controller3_state: NaN in `x_hat_0` was accepted and read
    /// with fmi3OK).
    #[test]
    fn a_state_with_a_non_finite_parameter_is_refused() {
        let fresh = ControllerFmu::from_config(&Config::default_quanser()).unwrap();
        let mut designed = fresh.clone();
        designed.exit_initialization(&Quiet).unwrap();
        for base in [&fresh, &designed] {
            assert!(base.deserialize(&state_bytes(base)).is_ok());
            let vectors: [fn(&mut Params) -> &mut Vec<f64>; 9] = [
                |p| &mut p.a,
                |p| &mut p.b,
                |p| &mut p.c,
                |p| &mut p.a_m,
                |p| &mut p.b_m,
                |p| &mut p.k,
                |p| &mut p.u_min,
                |p| &mut p.u_max,
                |p| &mut p.x_hat_0,
            ];
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for (i, field) in vectors.iter().enumerate() {
                    let mut f = base.clone();
                    field(&mut f.params)[0] = bad;
                    let e = base.deserialize(&state_bytes(&f)).err();
                    // (a designed state may be refused by its design first)
                    let named = std::ptr::eq(base, &fresh);
                    assert!(
                        e.as_deref()
                            .is_some_and(|e| !named || e.contains("non-finite")),
                        "vector {i} = {bad}: {e:?}"
                    );
                }
                for scalar in 0..2 {
                    let mut f = base.clone();
                    *[&mut f.params.bandwidth, &mut f.params.sample_period][scalar] = bad;
                    assert!(
                        base.deserialize(&state_bytes(&f)).is_err(),
                        "scalar {scalar} = {bad}"
                    );
                }
            }
        }
    }

    /// The controller's own tolerance (`larger` for `f64::max`) is bit for bit the
    /// layer's rule, [`fmi_layer::time_tolerance`], for every period and time it can see
    /// (periods finite and > 0, denormal included; times finite, 0, infinite, negative;
    /// either term the larger, and the two equal).
    #[test]
    fn tolerance_is_the_layers_rule_bit_for_bit() {
        let mut fmu = ControllerFmu::from_config(&Config::default_quanser()).unwrap();
        let periods = [1e-3, 1.0, 5e-324, 1e300, f64::MAX, 3.7e-7];
        let times = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e10,
            -1e10,
            1e-300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            2.5e12,
        ];
        for ts in periods {
            // a time where both terms are equal: 1e-4 ts = 16 eps |t|
            let equal = fmi_layer::time::PERIOD_FRACTION * ts / fmi_layer::time::ROUNDOFF;
            for t_start in [0.0, -3.0, 1e9] {
                fmu.params.sample_period = ts;
                fmu.t_start = t_start;
                for t in times.into_iter().chain([equal, -equal]) {
                    let want = fmi_layer::time_tolerance(ts, larger(t.abs(), t_start.abs()));
                    let got = fmu.tolerance(t);
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "T_s {ts}, t_start {t_start}, t {t}"
                    );
                }
            }
        }
    }

    /// The keyed forms the FMI 2 layer calls ([`Model::real_key`], `get_real_at`,
    /// `check_real_at`, `set_real_at`) do what the value-reference forms do, for every Real
    /// variable, before the design, at a pending sample and between samples; and a call
    /// that sets no variable marked by [`Model::real_in_check_reals`] is one that
    /// [`Model::check_reals`] accepts (so the layer may skip it).
    #[test]
    fn keyed_access_matches_the_value_reference_forms() {
        let mut fmu = ControllerFmu::from_config(&Config::default_quanser()).unwrap();
        let vr_of = |fmu: &ControllerFmu, name: &str| {
            fmu.description()
                .variables
                .iter()
                .find(|v| v.name == name)
                .map(|v| v.value_reference)
                .unwrap()
        };
        let (vr_y, vr_u_m) = (vr_of(&fmu, "y"), vr_of(&fmu, "u_m"));
        let check = |fmu: &ControllerFmu, what: &str| {
            let mut marked = 0;
            for vr in 0..fmu.table.slots.len() as u32 {
                let key = fmu.real_key(vr);
                assert_eq!(
                    fmu.get_real_at(key, vr).to_bits(),
                    fmu.get_real(vr).to_bits(),
                    "{what}: get vr {vr}"
                );
                for v in [-1.0, 0.0, 1e-3, 0.5, 2.0] {
                    assert_eq!(
                        fmu.check_real_at(key, vr, v),
                        fmu.check_real(vr, v),
                        "{what}: check vr {vr} = {v}"
                    );
                    let (mut a, mut b) = (fmu.clone(), fmu.clone());
                    a.set_real_at(key, vr, v);
                    b.set_real(vr, v);
                    assert_eq!(
                        state_bytes(&a),
                        state_bytes(&b),
                        "{what}: set vr {vr} = {v}"
                    );
                    if fmu.real_in_check_reals(vr) {
                        marked += 1;
                    } else {
                        assert_eq!(
                            fmu.check_reals(&[vr], &[v]),
                            Ok(()),
                            "{what}: vr {vr} = {v} is not marked"
                        );
                    }
                }
            }
            // k, u_min, u_max (m = 1): marked
            assert_eq!(marked, 3 * 5, "{what}");
        };
        check(&fmu, "instantiated");
        fmu.enter_initialization(0.0, None).unwrap();
        fmu.exit_initialization(&Quiet).unwrap();
        check(&fmu, "designed, a pending sample");
        let (ky, kum) = (fmu.real_key(vr_y), fmu.real_key(vr_u_m));
        fmu.set_real_at(ky, vr_y, 0.01);
        fmu.set_real_at(kum, vr_u_m, 0.2);
        fmu.do_step(0.0, 1.5e-3, &Quiet).unwrap();
        check(&fmu, "between two samples");
        fmu.do_step(1.5e-3, 0.5e-3, &Quiet).unwrap();
        check(&fmu, "after two samples, the third pending");
        assert_eq!(fmu.next_sample, 2.0);
    }

    /// The sample count is kept as `f64`, exact below 2^53: a serialized state with a
    /// larger count (no run reaches it) is refused, naming it; the serialized form of a
    /// count is the integer.
    #[test]
    fn the_sample_count_round_trips_and_a_huge_one_is_refused() {
        let mut fmu = ControllerFmu::from_config(&Config::default_quanser()).unwrap();
        fmu.enter_initialization(0.0, None).unwrap();
        fmu.exit_initialization(&Quiet).unwrap();
        fmu.do_step(0.0, 3e-3, &Quiet).unwrap();
        let bytes = state_bytes(&fmu);
        let back = fmu.deserialize(&bytes).unwrap();
        assert_eq!(back.next_sample, 3.0);
        assert_eq!(state_bytes(&back), bytes);
        for (count, ok) in [
            (1u64 << 53, true),
            ((1u64 << 53) + 1, false),
            (u64::MAX, false),
        ] {
            let mut big = fmu.clone();
            big.next_sample = count as f64;
            let mut bytes = state_bytes(&big);
            // the count is the only u64 of the payload equal to its value: patch it
            let at = bytes
                .windows(8)
                .position(|w| w == (count as f64 as u64).to_le_bytes())
                .expect("the count in the payload");
            bytes[at..at + 8].copy_from_slice(&count.to_le_bytes());
            match fmu.deserialize(&bytes) {
                Ok(s) => {
                    assert!(ok, "{count} accepted");
                    assert_eq!(s.next_sample, count as f64);
                }
                Err(e) => {
                    assert!(!ok, "{count} refused: {e}");
                    assert!(e.contains("exceeds 2^53"), "{e}");
                }
            }
        }
    }
}
