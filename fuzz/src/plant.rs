//! The plant FMU `FlexibleJoint` as a fuzz [`Target`](crate::fmi2::Target): the
//! `fmi2*` symbols that `export_fmi2!` defines here (it needs no resources). Mount as
//! `mod plant` next to `#[macro_use] mod fmi2` in a binary that does not also
//! mount `controller`.

use std::sync::OnceLock;

use crate::fmi2::Target;

// The FMU's fmi2* symbols, exported by this binary: the macro call of its shipped cdylib
// (fmus/*-fmi2/src/lib.rs); `linked_fmi2!` resolves them.
fmi_layer::export_fmi2!(flexjoint::fmu::FlexibleJointFmu);

/// The plant FMU, built once.
pub fn target() -> &'static Target {
    static T: OnceLock<Target> = OnceLock::new();
    T.get_or_init(|| Target {
        api: linked_fmi2!(),
        description: flexjoint::fmu::description(),
        resources: None,
        current_state: fmi_layer::fmi2::abi::current_state::<flexjoint::fmu::FlexibleJointFmu>,
        // as many as before issue 19's item 5 (the plant's call targets were not in it)
        max_inner_steps: 1e5,
        fixed_designs: false,
        // the integrator's substeps (capped at 1e9 by the plant)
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
