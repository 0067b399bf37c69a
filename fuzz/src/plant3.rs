//! The plant FMU `FlexibleJoint` through FMI 3.0 as a fuzz [`Target`](crate::fmi3::Target):
//! the `fmi3*` symbols that `export_fmi3!` defines here (the one line of
//! `fmus/plant-fmi3/src/lib.rs`); it needs no resources and has no Scheduled Execution.
//! Mount as `mod plant3` next to `#[macro_use] mod fmi3` in a binary that mounts no
//! other FMU.

use std::sync::OnceLock;

use fmi_layer::Model;

use crate::fmi3::Target;

fmi_layer::export_fmi3!(flexjoint::fmu::FlexibleJointFmu);

/// The plant FMU (FMI 3.0), built once.
pub fn target() -> &'static Target {
    static T: OnceLock<Target> = OnceLock::new();
    T.get_or_init(|| Target {
        api: linked_fmi3!(),
        vars: fmi_layer::fmi3::variables::Fmi3Description::derive(
            &flexjoint::fmu::description(),
            flexjoint::fmu::FlexibleJointFmu::CLOCKS,
        )
        .expect("FMI 3.0 variables"),
        resources: None,
        scheduled: false,
        // a set, step or restored state that would make an output non-finite is refused
        finite_outputs: true,
        current_state: fmi_layer::fmi3::abi::current_state::<flexjoint::fmu::FlexibleJointFmu>,
        // as many as before issue 19's item 5 (the plant's call targets were not in it)
        max_inner_steps: 1e5,
        fixed_designs: false,
        // the integrator's substeps
        inner_steps: |get, h| {
            let p = flexjoint::physics::JointParams {
                k_t: get("K_t"),
                k_s: get("K_s"),
                j_m: get("J_m"),
                d_m: get("D_m"),
                j_l: get("J_l"),
                d_l: get("D_l"),
                mgl: get("MgL"),
                u_max: get("u_max"),
            };
            f64::from(flexjoint::physics::substeps(&p, h).0)
        },
    })
}
