//! The flexible-joint plant (a two-mass torsional model) and its FMI 2.0
//! co-simulation FMU `FlexibleJoint`.
//!
//! - [`physics`]: parameters, state, equations of motion, the integrator,
//!   derived outputs and the encoder model;
//! - [`fmu`]: the model core [`fmu::FlexibleJointFmu`] and its variable table
//!   [`fmu::description`].

pub mod physics;
