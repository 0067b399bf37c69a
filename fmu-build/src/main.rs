//! `cargo run --release -p fmu-build`: builds target/fmu/UdeSmcController.fmu and
//! target/fmu/FlexibleJoint.fmu. See `--help` and [`fmu_build::run::Cli`].

use clap::Parser;

fn main() -> std::process::ExitCode {
    fmu_build::run::run(&fmu_build::run::Cli::parse())
}
