//! Any FMI 2.0 co-simulation FMU, loaded from its `.fmu` file through the `fmi` crate:
//! the plant FMU of the software-in-the-loop backend and both FMUs of the batch
//! co-simulation ([`crate::cosim`]).
//!
//! [`Fmu`] is the unpacked archive and its parsed `modelDescription.xml` (the archive is
//! checked by [`crate::fmu::check_archive`] before anything is extracted); [`Slave`] is
//! one co-simulation instance of it, addressed by value reference. Every call reports
//! anything but `fmi2OK` as an error (a warning included), with the function's name.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::traits::FmiImport;

/// The type of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// `Real` (`fmi2Real`, f64).
    Real,
    /// `Integer` (`fmi2Integer`, i32).
    Integer,
    /// `Boolean` (`fmi2Boolean`).
    Boolean,
    /// `String` or `Enumeration`: not settable through this module.
    Other,
}

/// One scalar variable of the model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// Name in `modelDescription.xml`.
    pub name: String,
    /// Value reference (unique per type only, as FMI 2.0 allows).
    pub vr: u32,
    /// Its type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
}

/// Status of an FMU call: `Ok` only for `fmi2OK` (a warning counts as a failure).
pub(crate) fn strict(call: &str, r: Result<Fmi2Res, Fmi2Error>) -> Result<(), String> {
    match r {
        Ok(Fmi2Res::OK) => Ok(()),
        Ok(other) => Err(format!("{call} returned fmi2{other:?} (not fmi2OK)")),
        Err(e) => Err(format!("{call} returned fmi2{e:?}")),
    }
}

/// An unpacked FMI 2.0 co-simulation FMU (removed from disk when dropped, after its
/// instances: a [`Slave`] holds the library, this holds the folder).
pub struct Fmu {
    import: Fmi2Import,
    path: PathBuf,
    model_identifier: String,
    vars: Vec<Var>,
    by_name: HashMap<String, usize>,
    can_get_and_set_fmu_state: bool,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("model_identifier", &self.model_identifier)
            .finish_non_exhaustive()
    }
}

impl Fmu {
    /// Check the archive ([`crate::fmu::check_archive`]), unpack and parse the FMI 2.0
    /// FMU at `path`; refuse one without a CoSimulation interface (a Model Exchange only
    /// FMU needs an integrator the runner does not have).
    pub fn open(path: &Path) -> Result<Self, String> {
        crate::fmu::check_archive(path)?;
        Self::open_checked(path)
    }

    /// Unpack and parse the FMU at `path`, whose archive
    /// [`crate::fmu::fmi_version`] checked and found FMI 2.0 (callers:
    /// [`crate::anyfmu::Fmu::open`]); refuse one without a CoSimulation interface (a
    /// Model Exchange only FMU needs an integrator the runner does not have).
    pub(crate) fn open_checked(path: &Path) -> Result<Self, String> {
        let import: Fmi2Import = fmi::import::from_path(path)
            .map_err(|e| format!("cannot import FMU {} (FMI 2.0): {e}", path.display()))?;
        let md = import.model_description();
        let cs = md.co_simulation.as_ref().ok_or_else(|| {
            format!(
                "{} is not a co-simulation FMU (its modelDescription.xml has no <CoSimulation> element; a Model Exchange FMU needs an integrator)",
                path.display()
            )
        })?;
        let model_identifier = cs.model_identifier.clone();
        crate::fmu::fmi2_platform_tuple_binary(&import, &model_identifier)?;
        let can_get_and_set_fmu_state = cs.can_get_and_set_fmu_state == Some(true);
        let vars: Vec<Var> = md
            .model_variables
            .variables
            .iter()
            .map(|v| Var {
                name: v.name.clone(),
                vr: v.value_reference,
                ty: match v.elem {
                    ScalarVariableElement::Real(_) => VarType::Real,
                    ScalarVariableElement::Integer(_) => VarType::Integer,
                    ScalarVariableElement::Boolean(_) => VarType::Boolean,
                    _ => VarType::Other,
                },
                causality: v.causality.clone(),
            })
            .collect();
        let by_name = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Fmu {
            import,
            path: path.to_path_buf(),
            model_identifier,
            vars,
            by_name,
            can_get_and_set_fmu_state,
        })
    }

    /// Whether its `<CoSimulation>` element declares `canGetAndSetFMUstate="true"`.
    pub fn can_get_and_set_fmu_state(&self) -> bool {
        self.can_get_and_set_fmu_state
    }

    /// The `fmi` crate's import (the unpacked folder, the parsed description).
    pub(crate) fn import(&self) -> &Fmi2Import {
        &self.import
    }

    /// The file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The co-simulation `modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.model_identifier
    }

    /// Every scalar variable, in modelDescription order.
    pub fn variables(&self) -> &[Var] {
        &self.vars
    }

    /// The variable called `name`.
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.by_name.get(name).map(|&i| &self.vars[i])
    }

    /// The Real variable `name` of causality `causality`, or a message naming what the
    /// FMU has instead (`what` says what the variable is for, e.g. `--plant-input`).
    pub fn port(&self, name: &str, causality: Causality, what: &str) -> Result<u32, String> {
        match self.var(name) {
            Some(v) if v.ty == VarType::Real && v.causality == causality => Ok(v.vr),
            Some(v) => Err(format!(
                "{what} `{name}` of {}: it is a {:?} {:?} variable, not a Real {causality:?}",
                self.path.display(),
                v.ty,
                v.causality
            )),
            None => {
                let have: Vec<&str> = self
                    .vars
                    .iter()
                    .filter(|v| v.ty == VarType::Real && v.causality == causality)
                    .map(|v| v.name.as_str())
                    .collect();
                Err(format!(
                    "{what} `{name}`: {} has no such variable; its Real {causality:?} variables are: {}",
                    self.path.display(),
                    if have.is_empty() {
                        "(none)".to_string()
                    } else {
                        have.join(", ")
                    }
                ))
            }
        }
    }

    /// `fmi2Instantiate` (co-simulation, not visible, logging off).
    pub fn instantiate(&self, instance_name: &str) -> Result<Slave, String> {
        let inst = self
            .import
            .instantiate_cs(instance_name, false, false)
            .map_err(|e| format!("fmi2Instantiate of {} failed: {e}", self.path.display()))?;
        Ok(Slave { inst })
    }
}

/// One co-simulation instance (freed with `fmi2FreeInstance` when dropped).
pub struct Slave {
    inst: InstanceCS,
}

impl std::fmt::Debug for Slave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Slave").finish_non_exhaustive()
    }
}

impl Slave {
    /// `fmi2SetupExperiment(tolerance undefined, start, stop)`.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), String> {
        strict(
            "fmi2SetupExperiment",
            self.inst.setup_experiment(None, start, stop),
        )
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<(), String> {
        strict(
            "fmi2EnterInitializationMode",
            self.inst.enter_initialization_mode(),
        )
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<(), String> {
        strict(
            "fmi2ExitInitializationMode",
            self.inst.exit_initialization_mode(),
        )
    }

    /// `fmi2SetReal` of one value.
    #[inline]
    pub fn set_real(&mut self, vr: u32, v: f64) -> Result<(), String> {
        match self.inst.set_real(&[vr], &[v]) {
            Ok(Fmi2Res::OK) => Ok(()),
            r => strict("fmi2SetReal", r),
        }
    }

    /// `fmi2SetReal` of several values (`vrs.len() == values.len()`).
    #[inline]
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        match self.inst.set_real(vrs, values) {
            Ok(Fmi2Res::OK) => Ok(()),
            r => strict("fmi2SetReal", r),
        }
    }

    /// `fmi2GetReal` of one value.
    #[inline]
    pub fn get_real(&mut self, vr: u32) -> Result<f64, String> {
        let mut out = [0.0];
        match self.inst.get_real(&[vr], &mut out) {
            Ok(Fmi2Res::OK) => Ok(out[0]),
            r => strict("fmi2GetReal", r).map(|()| out[0]),
        }
    }

    /// `fmi2GetReal` of several values into `out` (`vrs.len() == out.len()`).
    #[inline]
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), String> {
        match self.inst.get_real(vrs, out) {
            Ok(Fmi2Res::OK) => Ok(()),
            r => strict("fmi2GetReal", r),
        }
    }

    /// `fmi2SetInteger` of one value.
    pub fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), String> {
        strict("fmi2SetInteger", self.inst.set_integer(&[vr], &[v]))
    }

    /// `fmi2SetBoolean` of one value.
    pub fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), String> {
        strict(
            "fmi2SetBoolean",
            self.inst.set_boolean(&[vr], &[i32::from(v)]),
        )
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        match self.inst.do_step(t, h, true) {
            Ok(Fmi2Res::OK) => Ok(()),
            r => strict("fmi2DoStep", r),
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), String> {
        strict("fmi2Terminate", self.inst.terminate())
    }

    /// `fmi2Reset`: back to the state right after `fmi2Instantiate`.
    pub fn reset(&mut self) -> Result<(), String> {
        strict("fmi2Reset", self.inst.reset())
    }
}
