//! The software-in-the-loop joint: any FMI 2.0 or FMI 3.0 co-simulation plant FMU
//! (`--backend fmu --plant-fmu PLANT.fmu`; the version is the `fmiVersion` of its
//! `modelDescription.xml`, [`crate::import`]), stepped by the loop in place of the
//! hardware. Both versions go through the same code here: the loop, the safety checks,
//! the log and the summary do not depend on the version.
//!
//! Its time is the loop's sample time, as for the emulated joint: [`JointIo::read`] at
//! `t` advances the plant with `fmi2DoStep` / `fmi3DoStep(t_last, t - t_last)` (the last
//! command held on its input; the step length kept steady across the rounding of the
//! sample times, [`super::emulated::steady_step`]) and reads its output. The input is
//! `--plant-input` (default `u`, the command in A), the measurement `--plant-output`
//! (default `y`, rad); both must be Real (FMI 3.0: Float64) scalars of causality input
//! and output. An element of an FMI 3.0 array is named as FMI 2.0 names it (`z[1]`) and
//! can be the output (the array is read, the element picked), not the input (setting
//! one element of an array is refused, as is `--plant-set` of one). `--plant-set
//! NAME=VALUE` sets parameters (and other inputs) before initialization: Real / Float64,
//! Integer / Int32 and Boolean scalars. The FMU is initialized when the backend is
//! built, so a plant that refuses its configuration is a configuration error (exit 2),
//! as is an FMU without a co-simulation interface (Model Exchange, FMI 3.0 Scheduled
//! Execution).
//!
//! Failures: a step that does not return `fmi2OK` / `fmi3OK` (FMI 3.0: or that sets
//! `eventHandlingNeeded`, `earlyReturn` or `terminateSimulation`: the instance is made
//! without event mode and without early return), or an output that is not finite, is an
//! I/O error, i.e. a safety trip of the loop (exit 3); the plant is not stepped again.
//! The stop sets its input to 0 (reported as the zero write) and terminates it, unless
//! a call failed (an FMU after `fmi2Error` / `fmi3Error` is not called again; it is
//! simulated, so nothing moves whatever its input).

use std::path::Path;

use fmi::fmi2::schema::Causality;

use super::{IoError, JointIo, Reading, StopReport};
use crate::import::{Fmu, Instance, VarType};

/// The ports and parameters of the plant FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuPlantConfig {
    /// The Real input that receives the command `u` (A).
    pub input: String,
    /// The Real output that is the measurement `y` (rad).
    pub output: String,
    /// `NAME=VALUE` settings applied before initialization, in order.
    pub set: Vec<(String, String)>,
}

/// The plant FMU as the loop's joint.
pub struct FmuPlant {
    // declared before `fmu`: the instance is freed before its folder is removed
    slave: Instance,
    fmu: Fmu,
    input_vr: u32,
    output_vr: u32,
    time: f64,
    /// The last step (the same length every period, see
    /// [`super::emulated::steady_step`]: a plant that caches per step length keeps it).
    last_h: f64,
    u: f64,
    started: bool,
    /// No more steps (a step or the output failed).
    ended: bool,
    /// A call failed: the instance is not called again.
    failed: bool,
    terminated: bool,
    stopped: Option<StopReport>,
}

impl std::fmt::Debug for FmuPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuPlant")
            .field("fmu", &self.fmu)
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

fn set_text(fmu: &Fmu, slave: &mut Instance, name: &str, value: &str) -> Result<(), String> {
    let flag = format!("--plant-set {name}={value}");
    if let Some(why) = fmu.not_a_scalar(name) {
        return Err(format!("{flag}: {why}; --plant-set sets scalars"));
    }
    let Some(v) = fmu.var(name) else {
        let settable: Vec<&str> = fmu
            .variables()
            .iter()
            .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
            .map(|v| v.name.as_str())
            .collect();
        return Err(format!(
            "{flag}: {} has no variable `{name}`; its parameters and inputs are: {}",
            fmu.path().display(),
            settable.join(", ")
        ));
    };
    if !matches!(v.causality, Causality::Parameter | Causality::Input) {
        return Err(format!(
            "{flag}: `{name}` is a {:?} variable, not a parameter or input",
            v.causality
        ));
    }
    if let Some((array, n)) = fmu.array_of(v) {
        return Err(format!(
            "{flag}: `{name}` is an element of the FMI 3 array `{array}` ({n} values); setting one element of an array is not supported"
        ));
    }
    match v.ty {
        VarType::Real => {
            let x: f64 = value
                .parse()
                .map_err(|_| format!("{flag}: `{value}` is not a number"))?;
            if !x.is_finite() {
                return Err(format!("{flag}: the value must be finite"));
            }
            slave.set_real(v.vr, x)
        }
        VarType::Integer => {
            let x: i32 = value
                .parse()
                .map_err(|_| format!("{flag}: `{value}` is not an integer"))?;
            slave.set_integer(v.vr, x)
        }
        VarType::Boolean => {
            let x = match value {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return Err(format!("{flag}: `{value}` is not true/false")),
            };
            slave.set_boolean(v.vr, x)
        }
        VarType::Other => Err(format!(
            "{flag}: `{name}` is neither {}",
            if fmu.fmi_version() == 2 {
                "Real, Integer nor Boolean"
            } else {
                "Float64, Int32 nor Boolean (the FMI 3 types --plant-set sets)"
            }
        )),
    }
    .map_err(|e| format!("{flag}: the FMU refused it: {e}"))
}

impl FmuPlant {
    /// Load the plant FMU, check its ports, apply the settings and initialize it at
    /// `t = 0` with the input at 0.
    pub fn new(path: &Path, cfg: &FmuPlantConfig) -> Result<Self, String> {
        let fmu = Fmu::open(path)?;
        let input_vr = fmu.port(&cfg.input, Causality::Input, "--plant-input")?;
        let output_vr = fmu.port(&cfg.output, Causality::Output, "--plant-output")?;
        if let Some((array, n)) = fmu.var(&cfg.input).and_then(|v| fmu.array_of(v)) {
            return Err(format!(
                "--plant-input `{}`: an element of the FMI 3 array `{array}` ({n} values) of {}; the input must be a scalar (setting one element of an array is not supported)",
                cfg.input,
                path.display()
            ));
        }
        if cfg.set.iter().any(|(n, _)| *n == cfg.input) {
            return Err(format!(
                "--plant-set {}: that is the --plant-input the loop drives",
                cfg.input
            ));
        }
        let mut slave = fmu.instantiate("plant")?;
        slave.setup_experiment(0.0, None)?;
        for (n, v) in &cfg.set {
            set_text(&fmu, &mut slave, n, v)?;
        }
        slave.enter_initialization_mode()?;
        slave
            .set_real(input_vr, 0.0)
            .map_err(|e| format!("setting --plant-input {} = 0: {e}", cfg.input))?;
        slave.exit_initialization_mode().map_err(|e| {
            format!(
                "the plant FMU {} refused its configuration: {e}",
                path.display()
            )
        })?;
        Ok(FmuPlant {
            slave,
            fmu,
            input_vr,
            output_vr,
            time: 0.0,
            last_h: 0.0,
            u: 0.0,
            started: false,
            ended: false,
            failed: false,
            terminated: false,
            stopped: None,
        })
    }
}

impl JointIo for FmuPlant {
    fn name(&self) -> String {
        format!("fmu {}", self.fmu.model_identifier())
    }

    fn start(&mut self) -> Result<(), IoError> {
        self.started = true;
        self.stopped = None;
        Ok(())
    }

    fn read(&mut self, t: f64) -> Result<Reading, IoError> {
        if self.ended {
            return Err(IoError("the plant FMU failed before".into()));
        }
        let h = super::emulated::steady_step(t - self.time, self.last_h, t);
        if h > 0.0 {
            self.last_h = h;
            if let Err(e) = self.slave.do_step(self.time, h) {
                self.ended = true;
                // an FMI 3 terminateSimulation leaves the instance usable
                self.failed = !self.slave.terminate_requested();
                return Err(IoError(format!(
                    "plant FMU {} at t = {:.6} s (step {h:e} s): {e}",
                    self.fmu.model_identifier(),
                    self.time
                )));
            }
            self.time = t;
        }
        let y = match self.slave.get_real(self.output_vr) {
            Ok(y) => y,
            Err(e) => {
                self.ended = true;
                self.failed = true;
                return Err(IoError(format!("plant FMU output: {e}")));
            }
        };
        if !y.is_finite() {
            // the FMU answered: it is in a valid state, only its output is unusable
            self.ended = true;
            return Err(IoError(format!(
                "plant FMU {} output is not finite: y = {y} at t = {t:.6} s",
                self.fmu.model_identifier()
            )));
        }
        Ok(Reading {
            y,
            q_m: None,
            q_l_true: None,
            link_encoder: None,
            motor_encoder: None,
        })
    }

    fn write(&mut self, u: f64) -> Result<(), IoError> {
        if !self.started {
            return Err(IoError("write before start".into()));
        }
        if self.ended {
            return Err(IoError("the plant FMU failed before".into()));
        }
        self.slave
            .set_real(self.input_vr, u)
            .map_err(|e| IoError(format!("plant FMU input: {e}")))?;
        self.u = u;
        Ok(())
    }

    fn heartbeat(&mut self) -> Result<(), IoError> {
        Ok(())
    }

    fn stop(&mut self) -> StopReport {
        if let Some(r) = &self.stopped {
            return r.clone();
        }
        let mut rep = StopReport {
            zeroed: true,
            zero_attempts: 1,
            ..StopReport::default()
        };
        // The plant is simulated and never stepped after the stop, so nothing moves
        // whatever its input; a failed FMU (in its error state) is not called again.
        if !self.failed {
            if let Err(e) = self.slave.set_real(self.input_vr, 0.0) {
                rep.errors
                    .push(IoError(format!("setting the plant FMU input to 0: {e}")));
            }
        }
        self.u = 0.0;
        if !self.failed && !self.terminated {
            self.terminated = true;
            if let Err(e) = self.slave.terminate() {
                rep.errors.push(IoError(format!("plant FMU: {e}")));
            }
        }
        self.started = false;
        self.stopped = Some(rep.clone());
        rep
    }
}
