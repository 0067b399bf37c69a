//! udesmc: the observer-based sliding-mode controller of Patel et al. (a sliding-mode
//! controller whose perturbation is estimated by the uncertainty-and-disturbance
//! estimation technique, implemented with a state and perturbation observer that
//! needs only the measured output), as a sampled-data controller.
//!
//! - [`design`]: design math and checks, run once at configuration time;
//! - [`runtime`]: the allocation-free, deterministic controller step.

pub mod config;
pub mod design;
pub mod runtime;
