//! The flexible-joint plant (a two-mass torsional model) and its FMI 2.0
//! co-simulation FMU `FlexibleJoint`.
//!
//! - [`physics`]: parameters, state, equations of motion, the integrator,
//!   derived outputs and the encoder model;
//! - [`fmu`]: the model core [`fmu::FlexibleJointFmu`] and its variable table
//!   [`fmu::description`].

pub mod physics;
pub mod fmu;

// The C ABI (fmi2Instantiate, fmi2DoStep, ...) comes from the shared FMI layer.
// TODO: enable once `fmi_layer::export_fmi2!` has landed (fmi-layer/src/abi.rs).
// fmi_layer::export_fmi2!(fmu::FlexibleJointFmu);
