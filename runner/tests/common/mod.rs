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

/// The mock variables a test sets; every command starts with none of them inherited.
const MOCK_VARS: [&str; 9] = [
    "MOCK_HIL_FAIL",
    "MOCK_HIL_FAIL_ZERO",
    "MOCK_HIL_FAIL_ZERO_UNREAD",
    "MOCK_HIL_STALL",
    "MOCK_HIL_CLEAR_RESULT",
    "MOCK_HIL_DELAY",
    "MOCK_HIL_CLOCK",
    "MOCK_HIL_LINK_BIAS",
    "MOCK_HIL_LINK_MODE",
];

/// The HIL backend against the mock, logging and recording into `dir`, with `mode`
/// before `extra` and `after` last.
fn hil_command(dir: &Path, mode: &[&str], extra: &[&str], after: &[&str]) -> Command {
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--backend", "hil", "--volts-per-amp", "1.0", "--hil-lib"])
        .arg(mock_hil())
        .arg("--log")
        .arg(dir.join("log.csv"))
        .arg("--quiet")
        .args(mode)
        .args(extra)
        .args(after)
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .env("MOCK_HIL_STATE", dir.join("state.txt"));
    for v in MOCK_VARS {
        c.env_remove(v);
    }
    c
}

/// A runner command for the HIL backend against the mock, recording to `record`.
pub fn hil_run(dir: &Path, extra: &[&str]) -> Command {
    // normal scheduling on a shared machine stalls the loop for tens of ms: skip
    // those periods rather than trip (safety.rs tests --max-skip itself)
    let skip: &[&str] = if extra.contains(&"--max-skip") {
        &[]
    } else {
        &["--max-skip", "100000"]
    };
    hil_command(dir, &["--no-rt"], extra, skip)
}

/// [`hil_run`] without `--no-rt`: `SCHED_FIFO` if permitted (the runs that measure
/// control quality; on a loaded machine normal scheduling stalls the loop for tens of ms).
pub fn hil_run_rt(dir: &Path, extra: &[&str]) -> Command {
    // a fresh record for each command: the mock appends, and a run repeated by
    // [`output_unstalled`] must not see the calls of the run before
    for f in ["record.txt", "state.txt", "log.csv"] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    // this shared 2-core machine stalls a SCHED_FIFO loop on its own by a few periods
    // (CI: 3 periods late at period 1927 of a tracking run, five runs in a row while the
    // binary's other tests ran): skip such periods (--max-skip 20) instead of tripping;
    // the tests of the stall policy itself (safety.rs) pass their own --max-skip
    let skip: &[&str] = if extra.contains(&"--max-skip") {
        &[]
    } else {
        &["--max-skip", "20"]
    };
    hil_command(dir, &[], extra, skip)
}

/// Held while a real-time run executes: two `SCHED_FIFO` loops of one test binary on
/// this 2-core machine would stall each other.
pub fn rt_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Run to completion, capturing the output.
pub fn output(mut c: Command) -> Output {
    c.stdin(Stdio::null()).output().expect("run flexjoint-run")
}

/// [`output`] of a real-time run that is not about stalls: a stall of the shared machine
/// itself (a few ms, even under `SCHED_FIFO` when other builds run) trips it by design
/// (`--max-skip 2`). That is the environment, not the runner: rerun the command, at most
/// four times, and say so on stderr.
pub fn output_unstalled(make: impl Fn() -> Command) -> Output {
    let _rt = rt_lock();
    let mut o = output(make());
    for _ in 0..4 {
        if !String::from_utf8_lossy(&o.stdout).contains("stop: SAFETY TRIP: stall:") {
            break;
        }
        eprintln!("a stall of the machine tripped the real-time run; rerunning");
        o = output(make());
    }
    o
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

/// The CSV log: header names and rows; every row must be numbers only, as many as the
/// header names (how the run stopped is in its summary file, see [`summary`]).
pub fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(i, l)| {
            let row: Vec<f64> = l
                .split(',')
                .map(|v| {
                    v.parse().unwrap_or_else(|_| {
                        panic!("{}: line {}: `{v}` in {l:?}", path.display(), i + 2)
                    })
                })
                .collect();
            assert_eq!(row.len(), names.len(), "{}: line {}", path.display(), i + 2);
            row
        })
        .collect();
    (names, rows)
}

/// The summary file beside the log at `log` (`LOG.summary.json`), which must be there,
/// name the log and count its rows.
pub fn summary(log: &Path) -> flexjoint_run::sidecar::RunSummary {
    let s = flexjoint_run::sidecar::read(&flexjoint_run::sidecar::path_for(log))
        .unwrap_or_else(|e| panic!("the summary of {}: {e}", log.display()));
    assert_eq!(
        Some(s.log.as_str()),
        log.file_name().and_then(|n| n.to_str()),
        "{s:?}"
    );
    let (names, rows) = csv(log);
    assert_eq!(s.rows, Some(rows.len() as u64), "{}", log.display());
    let cols: Vec<&str> = s.columns.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(cols, names, "{}", log.display());
    s
}

/// The periods skipped after stalls (the log's `skipped` column summed).
pub fn skipped(dir: &Path) -> u64 {
    let (names, rows) = csv(&dir.join("log.csv"));
    let i = names
        .iter()
        .position(|n| n == "skipped")
        .expect("skipped column");
    rows.iter().map(|r| r[i] as u64).sum()
}

/// `periods` + `skipped periods` of the run's summary (stdout): every period of the
/// duration ran or was skipped after a stall (the machine is shared).
pub fn periods_and_skipped(out: &str) -> (u64, u64) {
    let num = |key: &str| -> u64 {
        let l = out
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("no `{key}` in\n{out}"));
        l[key.len()..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    (num("periods:"), num("skipped periods:"))
}

/// The stop in one line, from the summary file beside the log at `log` ([`summary`]):
/// `REASON; output zeroed (N write(s))` or `REASON; output NOT zeroed ...`.
pub fn stop_text(log: &Path) -> String {
    summary(log).stop.text
}

/// The mock's final hardware state (`MOCK_HIL_STATE`): key -> value.
pub fn hw_state(dir: &Path) -> std::collections::HashMap<String, String> {
    let text = std::fs::read_to_string(dir.join("state.txt")).unwrap_or_default();
    text.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// The hardware is safe: the output was zeroed by a successful write and the card closed,
/// or the watchdog is still armed (or expired) with a 0 V expiration state.
pub fn assert_hw_safe(dir: &Path, what: &str) {
    let s = hw_state(dir);
    let get = |k: &str| s.get(k).map(String::as_str).unwrap_or("?");
    let zeroed = get("output_v") == "0";
    let guarded = matches!(get("watchdog"), "armed" | "expired") && get("expiration_v") == "0";
    assert!(zeroed || guarded, "{what}: energized and unguarded: {s:?}");
}
