//! The flexible-joint plant (a two-mass torsional model) and its FMI 2.0
//! co-simulation FMU `FlexibleJoint`.
//!
//! - [`physics`]: parameters, state, equations of motion, the integrator,
//!   derived outputs and the encoder model;
//! - [`fmu`]: the model core [`fmu::FlexibleJointFmu`] and its variable table
//!   [`fmu::description`].

#![warn(missing_docs)]

pub mod fmu;
pub mod physics;

/// The C ABI (`fmi2Instantiate`, `fmi2DoStep`, ...), from the shared FMI layer.
///
/// Kept in its own module on purpose: the shims are `#[no_mangle]`, and the
/// packager links this crate's rlib next to the controller's (which exports the
/// same symbol names). In a module of its own the shims land in their own codegen
/// unit, which a binary that only calls [`fmu::description`] never pulls in, so
/// the two rlibs link together. This holds with the default profiles; with
/// `lto` or `codegen-units = 1` on such a binary the symbols would clash.
mod ffi {
    fmi_layer::export_fmi2!(crate::fmu::FlexibleJointFmu);
}
