//! Shared helpers of the runner's integration tests: the controller FMU (built once
//! per test binary into a temporary directory), the mock `libhil.so` (built once per
//! test binary), and running the `flexjoint-run` binary.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

/// Cargo's target directory: `CARGO_TARGET_DIR`, else `cargo metadata`.
pub fn target_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("CARGO_TARGET_DIR") {
            let d = PathBuf::from(d);
            return if d.is_absolute() {
                d
            } else {
                workspace().join(d)
            };
        }
        let out = Command::new(cargo())
            .args(["metadata", "--format-version", "1", "--no-deps"])
            .current_dir(workspace())
            .output()
            .expect("cargo metadata");
        assert!(out.status.success(), "cargo metadata failed");
        let text = String::from_utf8(out.stdout).unwrap();
        let key = "\"target_directory\":\"";
        let i = text.find(key).expect("target_directory in cargo metadata") + key.len();
        let j = text[i..].find('"').unwrap();
        PathBuf::from(text[i..i + j].replace("\\\\", "\\"))
    })
    .clone()
}

/// A fresh temporary directory for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexjoint-run-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The controller FMU, built once per test binary with
/// `cargo run --release -p fmu-build -- --only controller --out <tmp>`.
pub fn controller_fmu() -> PathBuf {
    static FMU: OnceLock<PathBuf> = OnceLock::new();
    FMU.get_or_init(|| {
        let dir =
            std::env::temp_dir().join(format!("flexjoint-run-fmu-build-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = Command::new(cargo())
            .args([
                "run",
                "--release",
                "-p",
                "fmu-build",
                "--",
                "--only",
                "controller",
                "--out",
            ])
            .arg(&dir)
            .current_dir(workspace())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .output()
            .expect("cargo run -p fmu-build");
        assert!(
            out.status.success(),
            "fmu-build failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let fmu = dir.join("UdeSmcController.fmu");
        assert!(fmu.is_file(), "{} missing", fmu.display());
        fmu
    })
    .clone()
}

/// The mock `libhil.so`, built once per test binary with `cargo build -p mock-hil`.
pub fn mock_hil() -> PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let out = Command::new(cargo())
            .args(["build", "-p", "mock-hil"])
            .current_dir(workspace())
            .output()
            .expect("cargo build -p mock-hil");
        assert!(
            out.status.success(),
            "building mock-hil failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lib = target_dir().join("debug").join("libhil.so");
        assert!(lib.is_file(), "{} missing", lib.display());
        lib
    })
    .clone()
}

/// The runner binary.
pub fn runner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flexjoint-run"))
}

/// A runner command for the HIL backend against the mock, recording to `record`.
pub fn hil_run(dir: &Path, extra: &[&str]) -> Command {
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--backend", "hil", "--volts-per-amp", "1.0", "--hil-lib"])
        .arg(mock_hil())
        .arg("--log")
        .arg(dir.join("log.csv"))
        .args(["--quiet", "--no-rt"])
        .args(extra)
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .env_remove("MOCK_HIL_FAIL")
        .env_remove("MOCK_HIL_DELAY")
        .env_remove("MOCK_HIL_CLOCK")
        .env_remove("MOCK_HIL_LINK_BIAS")
        .env_remove("MOCK_HIL_LINK_MODE");
    c
}

/// Run to completion, capturing the output.
pub fn output(mut c: Command) -> Output {
    c.stdin(Stdio::null()).output().expect("run flexjoint-run")
}

/// Output as text: `(exit code, stdout, stderr)`.
pub fn text(o: &Output) -> (i32, String, String) {
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// One recorded call: `(name, args, result)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Call {
    pub name: String,
    pub args: String,
    pub result: i64,
}

/// The mock's record.
pub fn record(dir: &Path) -> Vec<Call> {
    let text = std::fs::read_to_string(dir.join("record.txt")).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let (head, r) = l.rsplit_once(" -> ")?;
            let (name, args) = head.split_once(' ').unwrap_or((head, ""));
            Some(Call {
                name: name.to_string(),
                args: args.trim().to_string(),
                result: r.trim().parse().ok()?,
            })
        })
        .collect()
}

/// The value of `key=` in a recorded call's arguments.
pub fn arg<'a>(c: &'a Call, key: &str) -> Option<&'a str> {
    c.args
        .split(' ')
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
}

/// The CSV log: header names and rows.
pub fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (names, rows)
}
