//! The controller FMU `UdeSmcController` through FMI 3.0 as a fuzz
//! [`Target`](crate::fmi3::Target): the `fmi3*` symbols that `export_fmi3!` defines here
//! (the one line of `fmus/controller-fmi3/src/lib.rs`), the shipped quanser-2dsfj
//! configuration in a resources folder (a plain path, FMI 3.0's form). Mount as
//! `mod controller3` next to `#[macro_use] mod fmi3` in a binary that mounts no other FMU.

use std::sync::OnceLock;

use fmi_layer::Model;

use crate::fmi3::Target;

fmi_layer::export_fmi3!(udesmc::fmu::ControllerFmu);

/// The controller FMU (FMI 3.0), built once.
pub fn target() -> &'static Target {
    static T: OnceLock<Target> = OnceLock::new();
    T.get_or_init(|| {
        let text = include_str!("../../configs/quanser-2dsfj.toml");
        let cfg = udesmc::config::Config::from_toml_str(text).expect("shipped configuration");
        let md = udesmc::fmu::description(&cfg).expect("shipped configuration designs");
        let vars = fmi_layer::fmi3::variables::Fmi3Description::derive(
            &md,
            udesmc::fmu::ControllerFmu::CLOCKS,
        )
        .expect("FMI 3.0 variables");
        let dir = std::env::temp_dir().join(format!("udesmc-fuzz3-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary resources folder");
        std::fs::write(dir.join(udesmc::fmu::CONFIG_FILE), text).expect("config.toml");
        Target {
            api: linked_fmi3!(),
            vars,
            resources: Some(format!("{}/", dir.display())),
            scheduled: true,
            finite_outputs: true,
            current_state: fmi_layer::fmi3::abi::current_state::<udesmc::fmu::ControllerFmu>,
            // one second of 1 ms samples: each sample runs the same code
            max_inner_steps: 1e3,
            fixed_designs: true,
            // one sample per T_s
            inner_steps: |get, h| h / get("sample_period"),
        }
    })
}
