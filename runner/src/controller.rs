//! The controller FMU: the `UdeSmcController` FMU file itself (FMI 2.0 or FMI 3.0
//! co-simulation, the version by the `fmiVersion` of its `modelDescription.xml`),
//! opened and instantiated through the runner's one importer ([`crate::import`]), with
//! the value references the loop uses.
//!
//! FMI 3.0: the FMU is instantiated for co-simulation without event mode and without
//! early return; its array variables (`x_hat`, `e_hat`, ...) are read whole and named
//! element by element (`x_hat[1]`, ...) as the FMI 2.0 FMU names its scalars, so the log
//! and everything after it do not depend on the version.

use std::path::Path;

use fmi::fmi2::schema::Causality;

use crate::import::{Fmu, Instance, VarType, Variable};

/// The `modelIdentifier` the runner expects.
pub const MODEL_IDENTIFIER: &str = "UdeSmcController";

/// Outputs read every period, in this order (those the FMU has).
const OUTPUTS_FIXED: [&str; 2] = ["u", "y_m"];

/// The estimates read every period after [`OUTPUTS_FIXED`], in this order: every Real
/// output of these names (FMI 3.0: the arrays) or of their elements (FMI 2.0:
/// `x_hat[1]`, ...).
const OUTPUTS_ESTIMATES: [&str; 3] = ["x_hat", "e_hat", "sigma"];

/// The controller FMU instance with the value references the loop uses.
pub struct ControllerFmu {
    // declared before `fmu`: the instance is freed before its folder is removed
    inst: Instance,
    fmu: Fmu,
    /// The Real and Integer variables of the model description.
    vars: Vec<Variable>,
    in_vrs: [u32; 2],
    /// The value references of the outputs (FMI 3.0 arrays whole).
    out_vrs: Vec<u32>,
    /// Number of values [`Self::exchange`] gets (arrays count all their elements).
    n_out: usize,
    out_names: Vec<String>,
    terminated: bool,
}

impl std::fmt::Debug for ControllerFmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerFmu")
            .field("out_names", &self.out_names)
            .finish_non_exhaustive()
    }
}

/// The name of a variable without an FMI 2.0 element index (`x_hat[1]` -> `x_hat`).
fn base_name(name: &str) -> &str {
    name.split_once('[').map_or(name, |(b, _)| b)
}

impl ControllerFmu {
    /// Check, unpack and instantiate the FMU at `path` (co-simulation).
    pub fn open(path: &Path) -> Result<Self, String> {
        let fmu = Fmu::open(path)?;
        if fmu.model_identifier() != MODEL_IDENTIFIER {
            return Err(format!(
                "{} is `{}`, not the {MODEL_IDENTIFIER} controller FMU",
                path.display(),
                fmu.model_identifier()
            ));
        }
        let real = if fmu.fmi_version() == 2 {
            "Real"
        } else {
            "Float64"
        };
        let vars: Vec<Variable> = fmu
            .description()
            .variables()
            .iter()
            .filter(|v| matches!(v.ty, VarType::Real | VarType::Integer))
            .cloned()
            .collect();
        if let Some(v) = vars.iter().find(|v| v.len.is_none()) {
            return Err(format!(
                "{}: `{}` has a variable dimension",
                path.display(),
                v.name
            ));
        }
        let len = |v: &Variable| v.len.unwrap_or(0);
        let find = |name: &str, c: Causality| -> Result<&Variable, String> {
            vars.iter()
                .find(|v| v.name == name && v.ty == VarType::Real && v.causality == c)
                .ok_or_else(|| {
                    format!(
                        "{}: no {real} {c:?} variable `{name}` (is this a single-input single-output UdeSmcController?)",
                        path.display()
                    )
                })
        };
        let (y, u_m) = (find("y", Causality::Input)?, find("u_m", Causality::Input)?);
        if len(y) != 1 || len(u_m) != 1 {
            return Err(format!(
                "{}: `y` and `u_m` must be scalars (a single-input single-output controller)",
                path.display()
            ));
        }
        let in_vrs = [y.vr, u_m.vr];
        let mut out_vrs = Vec::new();
        let mut out_names = Vec::new();
        let mut n_out = 0;
        for n in OUTPUTS_FIXED {
            let v = find(n, Causality::Output)?;
            out_vrs.push(v.vr);
            out_names.push(n.to_string());
            n_out += len(v);
        }
        for n in OUTPUTS_ESTIMATES {
            for v in vars.iter().filter(|v| {
                v.ty == VarType::Real && v.causality == Causality::Output && base_name(&v.name) == n
            }) {
                out_vrs.push(v.vr);
                n_out += len(v);
                out_names.extend(fmu.description().element_names(v));
            }
        }
        let inst = fmu.instantiate("udesmc")?;
        Ok(ControllerFmu {
            inst,
            fmu,
            vars,
            in_vrs,
            out_vrs,
            n_out,
            out_names,
            terminated: false,
        })
    }

    /// The FMI major version of the loaded FMU (2 or 3).
    pub fn fmi_version(&self) -> u8 {
        self.fmu.fmi_version()
    }

    /// The variables (Real / Float64 and Integer / Int32) of the model description.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// The names of the outputs [`Self::exchange`] returns, in order (`u`, `y_m`,
    /// `x_hat[i]`, `e_hat[j]`, `sigma`).
    pub fn output_names(&self) -> &[String] {
        &self.out_names
    }

    /// Where the FMU was extracted.
    pub fn extraction_dir(&self) -> &Path {
        self.fmu.extraction_dir()
    }

    /// Set a parameter by name from text (Real: a float; Integer: an integer).
    /// Only `causality="parameter"` variables can be set.
    pub fn set_parameter(&mut self, name: &str, value: &str) -> Result<(), String> {
        let Some(v) = self.vars.iter().find(|v| v.name == name).cloned() else {
            let params: Vec<&str> = self
                .vars
                .iter()
                .filter(|v| v.causality == Causality::Parameter)
                .map(|v| v.name.as_str())
                .collect();
            return Err(format!(
                "the FMU has no variable `{name}`; its parameters are: {}",
                params.join(", ")
            ));
        };
        if v.causality != Causality::Parameter {
            return Err(format!(
                "`{name}` is a {:?} variable, not a parameter",
                v.causality
            ));
        }
        if v.len != Some(1) {
            return Err(format!(
                "--set {name}: `{name}` is an FMI 3 array of {} values; --set sets scalars",
                v.len.unwrap_or(0)
            ));
        }
        if v.ty == VarType::Real {
            let x: f64 = value
                .parse()
                .map_err(|_| format!("--set {name}={value}: `{value}` is not a number"))?;
            if !x.is_finite() {
                return Err(format!("--set {name}={value}: the value must be finite"));
            }
            self.inst
                .set_values(&[v.vr], &[x])
                .map_err(|e| e.with_args(&format!("({name} = {x})")))
        } else {
            let x: i32 = value
                .parse()
                .map_err(|_| format!("--set {name}={value}: `{value}` is not an integer"))?;
            self.inst
                .set_integer_vr(v.vr, x)
                .map_err(|e| e.with_args(&format!("({name} = {x})")))
        }
    }

    /// Set one scalar Real (FMI 3.0: Float64) tunable parameter by value reference,
    /// during the run (`fmi2SetReal` / `fmi3SetFloat64`; the FMU leaves its state
    /// untouched when it refuses, see the top-level README, "Tuning during a run").
    /// Allocation-free on every path, so the real-time thread may call it: a refusal is
    /// a fixed text, the FMU's own reason goes to the `log` backend (and to
    /// [`crate::import::capture_messages`], which the live scope's check instance,
    /// [`crate::scope::shadow::Shadow`], uses to show it).
    pub fn set_tunable(&mut self, vr: u32, x: f64) -> Result<(), &'static str> {
        self.inst
            .set_values(&[vr], &[x])
            .map_err(|e| e.fixed_text())
    }

    /// Read a Real variable by name.
    pub fn get_real_by_name(&mut self, name: &str) -> Result<f64, String> {
        let vr = self
            .vars
            .iter()
            .find(|v| v.name == name && v.ty == VarType::Real && v.len == Some(1))
            .map(|v| v.vr)
            .ok_or_else(|| format!("no scalar Real variable `{name}`"))?;
        let mut out = [0.0];
        self.inst
            .get_values(&[vr], &mut out)
            .map_err(|e| e.with_args(&format!("({name})")))?;
        Ok(out[0])
    }

    /// `fmi2SetupExperiment(start)`, `fmi2EnterInitializationMode`,
    /// `fmi2ExitInitializationMode` (the controller design runs here); FMI 3.0:
    /// `fmi3EnterInitializationMode(start)`, `fmi3ExitInitializationMode`.
    pub fn initialize(&mut self, start_time: f64) -> Result<(), String> {
        self.inst.setup_experiment(start_time, None)?;
        self.inst.enter_initialization_mode()?;
        self.inst
            .exit_initialization_mode()
            .map_err(|e| e.with_args(" (the controller design)"))
    }

    /// One exchange at a sample instant: set `y` and `u_m`, get the outputs
    /// ([`Self::output_names`]) into `out` (`out.len() >= output_names().len()`).
    #[inline]
    pub fn exchange(&mut self, y: f64, u_m: f64, out: &mut [f64]) -> Result<(), String> {
        self.inst
            .set_values(&self.in_vrs, &[y, u_m])
            .map_err(|e| e.with_args("(y, u_m)"))?;
        let n = self.n_out;
        self.inst
            .get_values(&self.out_vrs, &mut out[..n])
            .map_err(|e| e.with_args("(outputs)"))
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)` / `fmi3DoStep`
    /// (an FMI 3 FMU that asks for event handling or to terminate, or returns early,
    /// fails the step).
    #[inline]
    pub fn step(&mut self, t: f64, h: f64) -> Result<(), String> {
        self.inst.do_step(t, h)
    }

    /// `fmi2Terminate` / `fmi3Terminate` (once).
    pub fn terminate(&mut self) -> Result<(), String> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        Ok(self.inst.terminate()?)
    }
}
