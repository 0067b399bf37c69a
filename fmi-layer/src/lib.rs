//! The generic FMI 2.0 co-simulation layer shared by every udesmc FMU.
//!
//! - [`description`]: the variable table (one source of truth for the binary and `modelDescription.xml`);
//! - [`model`]: the trait a model core implements.

pub mod description;
pub mod model;

pub use description::*;
pub use model::{Log, Model};
