//! The checked-in `modelDescription/*.xml` are exactly what fmu-build writes now.

use std::path::{Path, PathBuf};

use fmu_build::run;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn assert_same_as_checked_in(model_identifier: &str, fresh: &str) {
    let path = workspace()
        .join("modelDescription")
        .join(format!("{model_identifier}.xml"));
    let refresh = "refresh with `cargo run -p fmu-build -- --write-model-descriptions modelDescription` \
                   (and review the diff)";
    let checked_in = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}; {refresh}", path.display()));
    if checked_in != fresh {
        let line = checked_in
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .map_or_else(
                || "the files differ in length".to_string(),
                |i| format!("first difference at line {}", i + 1),
            );
        panic!(
            "{} is out of date with the {model_identifier} variable table ({line}); {refresh}",
            path.display()
        );
    }
}

#[test]
fn plant_model_description_is_up_to_date() {
    let p = run::prepare_plant().expect("plant description");
    assert_eq!(p.description.model_identifier, "FlexibleJoint");
    assert_same_as_checked_in("FlexibleJoint", &p.xml);
}

#[test]
fn controller_model_description_is_up_to_date() {
    let config = workspace().join(run::DEFAULT_CONFIG);
    let p = run::prepare_controller(&config, run::DEFAULT_CONFIG).expect("controller design");
    assert_eq!(p.description.model_identifier, "UdeSmcController");
    assert_same_as_checked_in("UdeSmcController", &p.xml);
}
