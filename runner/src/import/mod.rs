//! The runner's one FMU importer: FMI 2.0 and FMI 3.0 co-simulation FMUs behind one
//! interface, used by the controller of every backend ([`crate::controller`]), the plant
//! of `--backend fmu` ([`crate::io::fmu_plant`]), the live scope's check instance and
//! both FMUs of the batch master ([`crate::cosim`]).
//!
//! - [`archive`]: the archive checked before anything is extracted, the version read
//!   without unpacking, the FMI 3.0 unpacking;
//! - [`description`]: one variable table for both versions (FMI 3.0 arrays element by
//!   element, as FMI 2.0 scalars);
//! - [`instance`]: one instance with the same calls for both versions, every status
//!   checked;
//! - `abi2`, `abi3`: the C calls of each version (all of the importer's `unsafe`):
//!   function pointers resolved once, no per-call lookup;
//! - [`messages`]: the FMUs' log messages captured as text on one thread.
//!
//! [`Fmu::open`] reads the `fmiVersion` of the archive's `modelDescription.xml` (no
//! flag), unpacks it (removed from disk when the [`Fmu`] is dropped, after its
//! instances) and parses its description through the `fmi` crate; an FMU without a
//! co-simulation interface is refused (Model Exchange needs an integrator, Scheduled
//! Execution a scheduler of clock activations: the runner has neither).
//!
//! Logging: FMI 2.0 instances are made with `loggingOn = false` (an FMU still reports
//! its errors); FMI 3.0 instances with `loggingOn = true` (so the reason of a failed
//! instantiation is logged), then `fmi3SetDebugLogging` turns every category off and the
//! FMU's `logStatusWarning`, `logStatusError` and `logStatusFatal` on (those it declares),
//! so the reasons of a failure reach the `log` facade as they do from an FMI 2.0 FMU; an
//! FMU that declares none of them keeps all its categories on.

mod abi2;
mod abi3;
pub mod archive;
pub mod description;
pub mod instance;
pub mod messages;

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::schema::Causality;
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;

pub use archive::{check_archive, check_archive_reader, fmi_version, unsafe_entry_reason};
pub use description::{Description, Var, VarType, Variable};
pub use instance::{CallError, Instance};
pub use messages::{capture_message, capture_messages};

/// `name` of a binding (the `Result` bindgen's dynamic loading gives each function), or
/// an error naming the missing function.
pub(crate) fn resolved<T: Copy>(name: &str, f: &Result<T, libloading::Error>) -> Result<T, String> {
    f.as_ref()
        .copied()
        .map_err(|e| format!("the FMU does not export {name}: {e}"))
}

/// `Ok(())` if a binding has every function named (fields of the bindgen binding `$b`),
/// else the error naming the first one missing: the binding's own methods would panic at
/// their first call.
macro_rules! require {
    ($b:expr; $($f:ident),+ $(,)?) => {
        (|| -> Result<(), String> {
            $( $crate::import::resolved(stringify!($f), &$b.$f)?; )+
            Ok(())
        })()
    };
}
pub(crate) use require;

/// The unpacked archive and its parsed description, of one version or the other.
// One per FMU file, held for the process: the sizes of the variants do not matter.
#[allow(clippy::large_enum_variant)]
enum Import {
    V2(Fmi2Import),
    V3(Fmi3Import),
}

/// An unpacked FMI 2.0 or FMI 3.0 co-simulation FMU.
pub struct Fmu {
    import: Import,
    path: PathBuf,
    model_identifier: String,
    description: Description,
    can_get_and_set_fmu_state: bool,
    /// FMI 3.0: the `logStatus*` categories the FMU declares.
    status_categories: Vec<String>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("fmi_version", &self.fmi_version())
            .field("model_identifier", &self.model_identifier)
            .finish_non_exhaustive()
    }
}

impl Fmu {
    /// Check ([`check_archive`]), unpack and parse the FMU at `path`, FMI 2.0 or FMI
    /// 3.0 by its `fmiVersion`; refuse one without a co-simulation interface.
    pub fn open(path: &Path) -> Result<Self, String> {
        match fmi_version(path)? {
            2 => Self::open2(path),
            _ => Self::open3(path),
        }
    }

    fn open2(path: &Path) -> Result<Self, String> {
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
        archive::fmi2_platform_tuple_binary(&import, &model_identifier)?;
        Ok(Fmu {
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state == Some(true),
            description: Description::fmi2(md),
            import: Import::V2(import),
            path: path.to_path_buf(),
            model_identifier,
            status_categories: Vec::new(),
        })
    }

    fn open3(path: &Path) -> Result<Self, String> {
        let import = archive::import3(path)
            .map_err(|e| format!("cannot import FMU {} (FMI 3.0): {e}", path.display()))?;
        let md = import.model_description();
        let Some(cs) = md.co_simulation.as_ref() else {
            let mut has = Vec::new();
            if md.model_exchange.is_some() {
                has.push("<ModelExchange>");
            }
            if md.scheduled_execution.is_some() {
                has.push("<ScheduledExecution>");
            }
            return Err(format!(
                "{} is not a co-simulation FMU (its FMI 3.0 modelDescription.xml has no <CoSimulation> element, only {}; Model Exchange needs an integrator and Scheduled Execution a scheduler, which the runner does not have)",
                path.display(),
                if has.is_empty() {
                    "no interface at all".to_string()
                } else {
                    has.join(" and ")
                }
            ));
        };
        let model_identifier = cs.model_identifier.clone();
        let status_categories = md
            .log_categories
            .as_ref()
            .map(|c| {
                c.categories
                    .iter()
                    .map(|c| c.name.clone())
                    .filter(|n| {
                        matches!(
                            n.as_str(),
                            "logStatusWarning" | "logStatusError" | "logStatusFatal"
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        Ok(Fmu {
            description: Description::fmi3(md, path),
            import: Import::V3(import),
            path: path.to_path_buf(),
            model_identifier,
            // FMI 3.0 FMU states are not used (the batch master designs every
            // controller initialization)
            can_get_and_set_fmu_state: false,
            status_categories,
        })
    }

    /// 2 or 3.
    pub fn fmi_version(&self) -> u8 {
        match self.import {
            Import::V2(_) => 2,
            Import::V3(_) => 3,
        }
    }

    /// The file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where it was unpacked.
    pub fn extraction_dir(&self) -> &Path {
        match &self.import {
            Import::V2(i) => i.archive_path(),
            Import::V3(i) => i.archive_path(),
        }
    }

    /// The co-simulation `modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.model_identifier
    }

    /// Its variable table.
    pub fn description(&self) -> &Description {
        &self.description
    }

    /// Every scalar (FMI 3.0: every element of an array), in modelDescription order.
    pub fn variables(&self) -> &[Var] {
        self.description.scalars()
    }

    /// The scalar called `name`.
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.description.var(name)
    }

    /// Why `name` is not a scalar the runner can use (an FMI 3.0 array variable, which
    /// is addressed element by element), if that is the case.
    pub fn not_a_scalar(&self, name: &str) -> Option<String> {
        self.description.not_a_scalar(name, &self.path)
    }

    /// If the scalar `var` is an element of an FMI 3.0 array: the array's name and size
    /// (such an element can be read, not set).
    pub fn array_of(&self, var: &Var) -> Option<(&str, usize)> {
        self.description.array_of(var)
    }

    /// The Real (FMI 3.0: Float64) scalar `name` of causality `causality`, or a message
    /// naming what the FMU has instead (`what` says what the variable is for, e.g.
    /// `--plant-input`).
    pub fn port(&self, name: &str, causality: Causality, what: &str) -> Result<u32, String> {
        self.description.port(name, causality, what, &self.path)
    }

    /// Whether instances can save and restore their state
    /// ([`Instance::save_fmu_state`]): an FMI 2.0 FMU that declares
    /// `canGetAndSetFMUstate`; FMI 3.0 FMUs are not asked (the batch master then designs
    /// every controller initialization).
    pub fn can_get_and_set_fmu_state(&self) -> bool {
        self.can_get_and_set_fmu_state
    }

    /// A co-simulation instance (`fmi2Instantiate` / `fmi3InstantiateCoSimulation`) with
    /// the logging set-up of the module documentation.
    pub fn instantiate(&self, instance_name: &str) -> Result<Instance, String> {
        let what = self.path.display().to_string();
        match &self.import {
            Import::V2(i) => {
                abi2::Instance2::instantiate(i, &self.model_identifier, instance_name, &what)
                    .map(Instance::v2)
            }
            Import::V3(i) => {
                let mut inst = abi3::Instance3::instantiate(
                    i,
                    &self.model_identifier,
                    instance_name,
                    true,
                    &what,
                )?;
                if !self.status_categories.is_empty() {
                    // every category off, then the status categories on
                    let off = inst.set_debug_logging(false, &[])?;
                    instance::check(3, "fmi3SetDebugLogging", off)
                        .map_err(|e| e.with_args("(off)"))?;
                    let cats: Vec<&str> =
                        self.status_categories.iter().map(String::as_str).collect();
                    let on = inst.set_debug_logging(true, &cats)?;
                    instance::check(3, "fmi3SetDebugLogging", on)?;
                }
                Ok(Instance::v3(inst, self.description.slots.clone()))
            }
        }
    }
}
