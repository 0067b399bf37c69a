//! The plant FMU `FlexibleJoint` (crate `flexjoint`).

use fmi_layer::ModelDescription;

/// modelIdentifier of the plant FMU (also the file name of the FMU and of its XML).
pub const MODEL_IDENTIFIER: &str = "FlexibleJoint";

/// The crate (cargo package) whose cdylib is the plant FMU's binary.
pub const CRATE: &str = "flexjoint";

/// The plant's variable table, from `flexjoint::fmu::description()`.
#[cfg(feature = "plant-api")]
pub fn description() -> Result<ModelDescription, String> {
    Ok(flexjoint::fmu::description())
}

/// The plant's variable table; this build of fmu-build lacks the `plant-api` feature.
#[cfg(not(feature = "plant-api"))]
pub fn description() -> Result<ModelDescription, String> {
    Err("this fmu-build was built without the `plant-api` feature \
         (flexjoint::fmu::description() had not landed yet)"
        .into())
}
