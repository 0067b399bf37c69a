//! `flexjoint-run`: the controller FMU in real time against the flexible joint.
//! See the crate documentation of `flexjoint_run` and `runner/README.md`.

fn main() -> std::process::ExitCode {
    flexjoint_run::cli::main()
}
