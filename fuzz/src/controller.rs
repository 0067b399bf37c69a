//! The controller FMU `UdeSmcController` as a fuzz [`Target`](crate::fmi2::Target):
//! the `fmi2*` symbols that `export_fmi2!` defines here, the shipped quanser-2dsfj configuration in a
//! resources folder (written once per process). Mount as `mod controller` next to
//! `#[macro_use] mod fmi2` in a binary that does not also mount `plant`.

use std::sync::OnceLock;

use crate::fmi2::Target;

// The FMU's fmi2* symbols, exported by this binary: the macro call of its shipped cdylib
// (fmus/*-fmi2/src/lib.rs); `linked_fmi2!` resolves them.
fmi_layer::export_fmi2!(udesmc::fmu::ControllerFmu);

/// The controller FMU, built once.
pub fn target() -> &'static Target {
    static T: OnceLock<Target> = OnceLock::new();
    T.get_or_init(|| {
        let text = include_str!("../../configs/quanser-2dsfj.toml");
        let cfg = udesmc::config::Config::from_toml_str(text).expect("shipped configuration");
        let description = udesmc::fmu::description(&cfg).expect("shipped configuration designs");
        let dir = std::env::temp_dir().join(format!("udesmc-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary resources folder");
        std::fs::write(dir.join(udesmc::fmu::CONFIG_FILE), text).expect("config.toml");
        let path = dir.display().to_string();
        assert!(
            path.starts_with('/') && !path.contains(['%', ' ', '?', '#']),
            "{path}"
        );
        Target {
            api: linked_fmi2!(),
            description,
            resources: Some(format!("file://{path}")),
            current_state: fmi_layer::fmi2::abi::current_state::<udesmc::fmu::ControllerFmu>,
            // one second of 1 ms samples: each sample runs the same code
            max_inner_steps: 1e3,
            fixed_designs: true,
            // one sample per T_s
            inner_steps: |get, h| h / get("sample_period"),
        }
    })
}
