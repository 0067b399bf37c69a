//! The generic FMI layers shared by every udesmc FMU: one per FMI version (2.0 and 3.0),
//! over one version-neutral model contract.
//!
//! A model core implements [`Model`]; a thin `cdylib` crate then exports the whole
//! FMI 2.0 co-simulation C API for it with one line (`export_fmi3!` for FMI 3.0):
//!
//! ```ignore
//! fmi_layer::export_fmi2!(my_crate::MyModel);
//! ```
//!
//! - [`description`]: the variable table (one source of truth for the binary and `modelDescription.xml`);
//! - [`model`]: the trait a model core implements;
//! - `shared` (crate-private): the version-neutral instance core both versions run on:
//!   the C boundary's handles, panic guard and FMU-state functions, the lifecycle and
//!   step rules, the two-phase setter;
//! - [`fmi2`]: FMI 2.0 co-simulation: `fmi2::state` (the state machine and allowed-state
//!   masks), `fmi2::abi` (the C types and shims, all `unsafe` code of FMI 2, and
//!   [`export_fmi2!`]) and the instance logic between them;
//! - [`envelope`]: the serialized FMU-state format;
//! - [`bytes`]: helpers for [`Model::serialize`] / [`Model::deserialize`];
//! - [`logger`]: log category names;
//! - [`uri`]: `fmuResourceLocation` parsing;
//! - [`units`]: unit names and their SI base units (`<UnitDefinitions>`);
//! - [`time`]: when two times are the same instant (one rule for every FMU);
//! - [`fmi3`]: the FMI 3.0 layer (variables derived from the FMI 2.0-style table, state
//!   machine, instance, C ABI, [`export_fmi3!`]).

#![warn(missing_docs)]

pub mod bytes;
pub mod description;
pub mod envelope;
pub mod fmi2;
pub mod fmi3;
pub mod logger;
pub mod model;
mod shared;
pub mod time;
pub mod units;
pub mod uri;

pub use description::*;
pub use fmi2::state::{FmiState, Func, Status};
pub use logger::{STANDARD_LOG_CATEGORIES, with_standard_log_categories};
pub use model::{ClockSpec, Log, Model};
pub use time::{same_instant, time_tolerance};
pub use units::BaseUnit;

/// The layer never calls the host's `allocateMemory` or `freeMemory` (the models use
/// Rust's allocator), so they may be NULL, and `modelDescription.xml` declares
/// `canNotUseMemoryManagementFunctions="true"` (FMI 2.0, section 4.3.1).
pub const CAN_NOT_USE_MEMORY_MANAGEMENT_FUNCTIONS: bool = true;
