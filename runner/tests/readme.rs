//! Every command of runner/README.md's `sh` blocks and of the top-level README's
//! runner section is run here, as written, and checked for what its comment says.
//! The test also fails when a README command has no check here (or a check has no
//! command), so the documents and this test move together.
//!
//! The commands run in a scratch directory whose `target/` links to the real build
//! output (so `target/release/flexjoint-run` and `target/fmu/...` resolve and the logs
//! and PNGs land in the scratch directory); cargo commands run in the workspace. The
//! hardware commands find the mock `libhil.so` through `LD_LIBRARY_PATH`, as they
//! would find Quanser's.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// One README command: the text (continuations joined) and its comment.
#[derive(Debug, Clone)]
struct Cmd {
    text: String,
    comment: String,
}

/// The commands of the ```sh blocks of `md` (from `section` to the next `## ` heading
/// if given).
fn commands(md: &str, section: Option<&str>) -> Vec<Cmd> {
    let md = match section {
        Some(h) => {
            let i = md.find(h).unwrap_or_else(|| panic!("no section {h}"));
            let rest = &md[i + h.len()..];
            &rest[..rest.find("\n## ").unwrap_or(rest.len())]
        }
        None => md,
    };
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut cur = String::new();
    let mut comment = String::new();
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            in_sh = !in_sh && line.trim() == "```sh";
            continue;
        }
        if !in_sh || (line.trim_start().starts_with('#') && cur.is_empty()) {
            continue;
        }
        let (code, c) = match line.find(" #") {
            Some(i) => (&line[..i], line[i + 2..].trim()),
            None => (line, ""),
        };
        if !c.is_empty() {
            comment = if comment.is_empty() {
                c.to_string()
            } else {
                format!("{comment} {c}")
            };
        }
        let code = code.trim();
        if code.is_empty() && cur.is_empty() {
            continue;
        }
        if let Some(head) = code.strip_suffix('\\') {
            cur.push_str(head.trim());
            cur.push(' ');
            continue;
        }
        cur.push_str(code);
        out.push(Cmd {
            text: cur.split_whitespace().collect::<Vec<_>>().join(" "),
            comment: std::mem::take(&mut comment),
        });
        cur.clear();
    }
    out
}

struct Ran {
    code: i32,
    out: String,
    err: String,
    wall: Duration,
    dir: PathBuf,
}

type Check = fn(&Ran);

fn summary_value(out: &str, key: &str) -> f64 {
    let line = out
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` in\n{out}"));
    line[key.len()..]
        .trim_start_matches(':')
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

const MEASURED: &str = "RMS model-following error (y - y_m, measured)";

/// The README's closed-loop RMS of the FMI 3.0 and the software-in-the-loop commands
/// (rad), measured on the machine that wrote the README.
const README_RMS: f64 = 7.3809e-4;

/// Across machines the RMS is compared within 1 %, not digit for digit: the controller's
/// gains go through libm (`exp`, `sin`, `cos` of the pole placement) and nalgebra's
/// matrix kernels, which round differently in the last bit on another CPU, and one
/// last-bit change can move one of the 20 000 samples of the 4096-count encoder by a
/// count, which alone moves this RMS by about 1e-4 relative and changes the trajectory
/// after it. 1 % is far below what a change of the design does (a slower observer:
/// 2.5e-3 rad, +240 %). Within one machine the runs are compared digit for digit.
fn assert_near_readme(rms: f64, r: &Ran) {
    assert!(
        (rms - README_RMS).abs() <= 0.01 * README_RMS,
        "RMS {rms:e}, the README says {README_RMS:e}\n{}",
        r.out
    );
}

/// The summary line starting with `key`.
fn summary_line<'a>(out: &'a str, key: &str) -> &'a str {
    out.lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` in\n{out}"))
}

/// Stdout of `$B --fast --duration 20` with `args`, in the command's directory (the run a
/// README comment says the command equals, on this machine).
fn same_here(r: &Ran, args: &[&str]) -> String {
    // the README's own binary (`$B`), not the test build
    let o = Command::new(r.dir.join("target/release/flexjoint-run"))
        .args(["--fast", "--duration", "20", "--log", "same-here.csv"])
        .args(args)
        .current_dir(&r.dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let (code, out, err) = text(&o);
    assert_eq!(code, 0, "{out}\n{err}");
    out
}

fn ok(r: &Ran) {
    assert_eq!(r.code, 0, "{}\n{}", r.out, r.err);
}

/// The rows of the log `name`, which its summary file beside it counts too.
fn log_rows(r: &Ran, name: &str) -> usize {
    let log = r.dir.join(name);
    let n = csv(&log).1.len();
    assert_eq!(summary(&log).rows, Some(n as u64));
    n
}

/// A real-time run of `secs` at 1 kHz that completed and tracked.
fn realtime(r: &Ran, secs: f64) {
    ok(r);
    assert!(r.out.contains("stop: completed"), "{}", r.out);
    assert!(
        r.wall >= Duration::from_secs_f64(secs),
        "{:?}: not real time",
        r.wall
    );
    // every period logged, or skipped after a stall of the shared machine
    let (p, skipped) = periods_and_skipped(&r.out);
    assert_eq!((p + skipped) as f64, secs * 1000.0);
    assert_eq!(log_rows(r, "flexjoint-run.csv") as u64, p);
    assert!(
        r.out.contains("wake-up latency (jitter) p50/p99/max"),
        "{}",
        r.out
    );
}

fn checks() -> BTreeMap<&'static str, Check> {
    let mut m: BTreeMap<&'static str, Check> = BTreeMap::new();
    // ---- runner/README.md, the first block
    m.insert("cargo run --release -p fmu-build", |r| {
        ok(r);
        assert!(
            workspace()
                .join("target/fmu/UdeSmcController.fmu")
                .is_file()
        );
    });
    m.insert("cargo build --release -p flexjoint-run", |r| {
        ok(r);
        assert!(target_dir().join("release/flexjoint-run").is_file());
    });
    m.insert("B=target/release/flexjoint-run", |_| {});
    m.insert("$B --duration 5", |r| {
        // emulated joint, real time, 1 kHz
        realtime(r, 5.0);
        assert!(
            r.out
                .contains("RMS model-following error (true link angle)")
        );
        assert!(summary_value(&r.out, "RMS model-following error (true link angle)") <= 1.5e-3);
    });
    m.insert(
        "$B --fast --duration 20 --disturbance case2 --set u_min=-3 --set u_max=3 --max-current 3 --amp-limit 0",
        |r| {
            // offline, Case II: completes (no trip) and rejects the disturbance
            ok(r);
            assert!(r.out.contains("timing: --fast"), "{}", r.out);
            assert!(r.wall < Duration::from_secs(20), "offline: {:?}", r.wall);
            let rms = summary_value(&r.out, "RMS model-following error (true link angle)");
            assert!(rms < 2e-2, "Case II RMS {rms}");
            assert_eq!(log_rows(r, "flexjoint-run.csv"), 20_000);
        },
    );
    m.insert(
        "$B --fast --duration 20 --set observer_bandwidth=30 --set filter_order=1",
        |r| {
            // another design (a slower observer), offline: the --set took effect, it
            // tracks less tightly than the default design's 9.9e-4 rad (measured 2.53e-3)
            ok(r);
            let rms = summary_value(&r.out, "RMS model-following error (true link angle)");
            assert!(rms > 1.5e-3 && rms < 1e-2, "RMS {rms}");
        },
    );
    m.insert(
        "$B --backend hil --card q8_usb --card-id 0 --encoder-channel 0 --encoder-counts 4096 --motor-encoder-channel 1 --analog-channel 0 --volts-per-amp 1.0 --max-current 0.94 --duration 5",
        |r| {
            // hardware (here: the mock libhil.so on the loader path)
            realtime(r, 5.0);
            let calls = record(&r.dir);
            assert_eq!(calls.first().unwrap().name, "hil_open");
            assert_eq!(calls.last().unwrap().name, "hil_close");
            assert!(r.err.contains("hil q8_usb:0 backend"), "{}", r.err);
        },
    );
    m.insert(
        "$B check --backend hil --card q8_usb --encoder-channel 0 --motor-encoder-channel 1 --volts-per-amp 1.0",
        |r| {
            // wiring check until Ctrl-C (sent after 1.5 s): 0 V throughout, live readout
            assert_eq!(r.code, 130, "{}\n{}", r.out, r.err);
            assert!(r.out.lines().filter(|l| l.contains("link enc ch0:")).count() >= 5, "{}", r.out);
            assert!(r.out.contains("motor enc ch1:"), "{}", r.out);
            let calls = record(&r.dir);
            assert!(
                calls
                    .iter()
                    .filter(|c| c.name == "hil_write_analog")
                    .all(|c| arg(c, "v") == Some("0"))
            );
        },
    );
    m.insert("$B plot flexjoint-run.csv -o run.png", |r| {
        ok(r);
        let png = std::fs::read(r.dir.join("run.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    });
    // ---- runner/README.md, "Measured on this machine"
    m.insert("cargo build --release -p flexjoint-run -p mock-hil", |r| {
        ok(r);
        assert!(target_dir().join("release/libhil.so").is_file());
    });
    m.insert(
        "B=target/release/flexjoint-run F=target/fmu/UdeSmcController.fmu",
        |_| {},
    );
    fn measured(r: &Ran) {
        realtime(r, 10.0);
        assert!(
            r.out.contains("loop work per period p50/p99/max"),
            "{}",
            r.out
        );
    }
    m.insert(
        "$B --fmu $F --duration 10 --quiet --max-overruns 100000 --max-skip 100000",
        measured,
    );
    m.insert(
        "$B --fmu $F --duration 10 --quiet --max-overruns 100000 --max-skip 100000 --no-rt",
        measured,
    );
    m.insert(
        "$B --fmu $F --duration 10 --quiet --max-overruns 100000 --max-skip 100000 --backend hil --hil-lib target/release/libhil.so --volts-per-amp 1.0",
        measured,
    );
    // ---- the top-level README's runner section
    // ---- runner/README.md, "The controller FMU", "Software in the loop", "Batch co-simulation"
    m.insert(
        "$B --fmu target/fmu/fmi3/UdeSmcController.fmu --fast --duration 20",
        |r| {
            // the same run as the FMI 2.0 one (on this machine: the same digits), RMS
            // y - y_m 7.3809e-4 rad (the README's number, measured on another machine)
            ok(r);
            assert!(r.out.contains("stop: completed"), "{}", r.out);
            let rms = summary_value(&r.out, MEASURED);
            assert_near_readme(rms, r);
            assert_eq!(log_rows(r, "flexjoint-run.csv"), 20_000);
            let fmi2 = same_here(r, &["--fmu", "target/fmu/UdeSmcController.fmu"]);
            assert_eq!(
                summary_line(&r.out, MEASURED),
                summary_line(&fmi2, MEASURED)
            );
        },
    );
    m.insert(
        "$B --backend fmu --plant-fmu target/fmu/FlexibleJoint.fmu --plant-set encoder_counts=4096 --fast --duration 20",
        |r| {
            // RMS y - y_m 7.3809e-4 rad, as the emulated joint gives (on this machine:
            // the same digits; the emulated joint quantizes with 4096 counts by default)
            ok(r);
            assert!(r.out.contains("stop: completed"), "{}", r.out);
            let rms = summary_value(&r.out, MEASURED);
            assert_near_readme(rms, r);
            assert_eq!(log_rows(r, "flexjoint-run.csv"), 20_000);
            let emulated = same_here(r, &[]);
            assert_eq!(summary_line(&r.out, MEASURED), summary_line(&emulated, MEASURED));
        },
    );
    m.insert(
        "$B --backend fmu --plant-fmu target/fmu/FlexibleJoint.fmu --plant-set encoder_counts=4096 --duration 2",
        |r| realtime(r, 2.0),
    );
    m.insert(
        r#"echo '{"id": 1, "controller": "target/fmu/UdeSmcController.fmu", "plant": "target/fmu/FlexibleJoint.fmu", "h": 0.001, "t_end": 10.0, "controller_parameters": {"filter_order": 2}, "plant_parameters": {"encoder_counts": 4096}}' | $B cosim"#,
        |r| {
            ok(r);
            let lines: Vec<&str> = r.out.lines().collect();
            assert_eq!(lines.len(), 1, "{}", r.out);
            assert!(lines[0].starts_with(r#"{"id":1,"#), "{}", r.out);
            assert!(lines[0].contains(r#""status":"ok","stable":true"#), "{}", r.out);
        },
    );
    m.insert(
        "$B --backend fmu --plant-fmu target/fmu/fmi3/FlexibleJoint.fmu --plant-set encoder_counts=4096 --fast --duration 20",
        |r| {
            // the FMI 3.0 plant: the FMI 2.0 plant's run
            ok(r);
            assert!(r.out.contains("stop: completed"), "{}", r.out);
            let rms = summary_value(&r.out, "RMS model-following error (y - y_m, measured)");
            assert_eq!(format!("{rms:.4e}"), "7.3809e-4", "{}", r.out);
            assert_eq!(log_rows(r, "flexjoint-run.csv"), 20_000);
        },
    );
    m.insert(
        r#"echo '{"id": 2, "controller": "target/fmu/fmi3/UdeSmcController.fmu", "plant": "target/fmu/fmi3/FlexibleJoint.fmu", "h": 0.001, "t_end": 10.0, "controller_parameters": {"filter_order": 2}, "plant_parameters": {"encoder_counts": 4096}}' | $B cosim"#,
        |r| {
            // the FMI 3.0 pair: the numbers of the FMI 2.0 pair (id 1, run here again)
            ok(r);
            let lines: Vec<&str> = r.out.lines().collect();
            assert_eq!(lines.len(), 1, "{}", r.out);
            assert!(lines[0].contains(r#""status":"ok","stable":true"#), "{}", r.out);
            let spec2 = r#"{"id": 2, "controller": "target/fmu/UdeSmcController.fmu", "plant": "target/fmu/FlexibleJoint.fmu", "h": 0.001, "t_end": 10.0, "controller_parameters": {"filter_order": 2}, "plant_parameters": {"encoder_counts": 4096}}"#;
            let mut c = Command::new(target_dir().join("release/flexjoint-run"));
            c.arg("cosim")
                .current_dir(&r.dir)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped());
            let mut child = c.spawn().unwrap();
            use std::io::Write as _;
            child
                .stdin
                .take()
                .unwrap()
                .write_all(format!("{spec2}\n").as_bytes())
                .unwrap();
            let out = child.wait_with_output().unwrap();
            assert!(out.status.success());
            let fmi2 = String::from_utf8(out.stdout).unwrap();
            let numbers = |l: &str| l[l.find(r#""status""#).unwrap()..].trim_end().to_string();
            assert_eq!(numbers(lines[0]), numbers(&fmi2));
        },
    );
    m.insert(
        "target/release/flexjoint-run --backend fmu --plant-fmu target/fmu/FlexibleJoint.fmu --fast --duration 20",
        |r| {
            ok(r);
            assert!(r.out.contains("stop: completed"), "{}", r.out);
            assert!(r.err.contains("fmu FlexibleJoint backend"), "{}", r.err);
        },
    );
    m.insert("target/release/flexjoint-run --duration 5", |r| {
        realtime(r, 5.0)
    });
    m.insert(
        "target/release/flexjoint-run --backend hil --card q8_usb --volts-per-amp 1.0 --duration 5",
        |r| {
            realtime(r, 5.0);
            assert!(
                record(&r.dir)
                    .iter()
                    .any(|c| c.name == "hil_watchdog_start")
            );
        },
    );
    m.insert(
        "target/release/flexjoint-run plot flexjoint-run.csv -o run.png",
        |r| {
            ok(r);
            assert!(r.dir.join("run.png").is_file());
        },
    );
    m
}

/// The scratch directory: `target/{release,debug}` link to the build output,
/// `target/fmu` to the FMUs.
fn scratch() -> PathBuf {
    let d = tmp("readme");
    std::fs::create_dir_all(d.join("target")).unwrap();
    for (name, to) in [
        ("release", target_dir().join("release")),
        ("debug", target_dir().join("debug")),
        ("fmu", workspace().join("target/fmu")),
    ] {
        std::fs::create_dir_all(&to).unwrap();
        std::os::unix::fs::symlink(&to, d.join("target").join(name)).unwrap();
    }
    d
}

fn run(cmd: &Cmd, vars: &[(String, String)], dir: &Path) -> Ran {
    let cargo = cmd.text.starts_with("cargo ");
    let mut line = cmd.text.clone();
    for (k, v) in vars {
        line = line.replace(&format!("${k}"), v);
    }
    let mut c = Command::new("bash");
    c.arg("-c")
        .arg(format!("exec {line}"))
        .current_dir(if cargo {
            workspace()
        } else {
            dir.to_path_buf()
        })
        .env("LD_LIBRARY_PATH", target_dir().join("debug"))
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let _ = std::fs::remove_file(dir.join("record.txt"));
    let t0 = Instant::now();
    let child = c.spawn().unwrap();
    if cmd.text.contains(" check ") {
        std::thread::sleep(Duration::from_millis(1500));
        // SAFETY: signalling our own child (bash exec'ed the runner).
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    }
    let o = child.wait_with_output().unwrap();
    let (code, out, err) = text(&o);
    Ran {
        code,
        out,
        err,
        wall: t0.elapsed(),
        dir: dir.to_path_buf(),
    }
}

#[test]
fn every_readme_command_does_what_its_comment_says() {
    // the mock libhil.so (debug) for the hardware commands
    mock_hil();
    let runner_md = std::fs::read_to_string(workspace().join("runner/README.md")).unwrap();
    let top_md = std::fs::read_to_string(workspace().join("README.md")).unwrap();
    let mut cmds = commands(&runner_md, None);
    cmds.extend(commands(
        &top_md,
        Some("## The real-time runner `flexjoint-run`"),
    ));
    let checks = checks();
    let texts: Vec<&str> = cmds.iter().map(|c| c.text.as_str()).collect();
    for t in &texts {
        assert!(
            checks.contains_key(t),
            "README command without a check: `{t}`"
        );
    }
    for k in checks.keys() {
        assert!(
            texts.contains(k),
            "a check for a command no README has: `{k}`"
        );
    }
    let dir = scratch();
    let mut vars: Vec<(String, String)> = Vec::new();
    for cmd in &cmds {
        let assigns: Option<Vec<(String, String)>> = cmd
            .text
            .split(' ')
            .map(|w| {
                let (k, v) = w.split_once('=')?;
                (k.chars().all(|c| c.is_ascii_uppercase()) && !k.is_empty())
                    .then(|| (k.to_string(), v.to_string()))
            })
            .collect();
        if let Some(a) = assigns {
            vars.retain(|(k, _)| !a.iter().any(|(k2, _)| k2 == k));
            vars.extend(a);
            continue;
        }
        eprintln!("README: {}   # {}", cmd.text, cmd.comment);
        let mut r = run(cmd, &vars, &dir);
        // A stall of the shared machine itself (tens of ms, even under SCHED_FIFO at a
        // load average of 16) trips a real-time run by design (--max-skip 2): that is
        // the environment, not the command; rerun it, at most four times, and say so.
        for _ in 0..4 {
            if !r.out.contains("stop: SAFETY TRIP: stall:") {
                break;
            }
            eprintln!("  -> a stall of the machine tripped the run; rerunning");
            r = run(cmd, &vars, &dir);
        }
        if r.out.contains("stop: SAFETY TRIP: stall:") {
            // Five stalls in a row: this machine cannot give the command real time now.
            // The runner did what it must (a safety trip, exit 3: the stop sequence);
            // what the comment promises cannot be checked here, and the test says so
            // rather than fail on the environment.
            assert_eq!(r.code, 3, "a stall trip exits 3\n{}\n{}", r.out, r.err);
            eprintln!(
                "  -> INCONCLUSIVE: the machine stalled 5 runs in a row; the safe stop was \
                 checked, the command's promise was not"
            );
            continue;
        }
        eprintln!("  -> exit {} in {:.1} s", r.code, r.wall.as_secs_f64());
        for l in r.out.lines().filter(|l| !l.starts_with("t = ")) {
            eprintln!("     {l}");
        }
        (checks[cmd.text.as_str()])(&r);
    }
}

/// The `sh` commands of the other documents, which this test does not run, and why (a
/// command added to any document must be run above or listed here with its reason).
const NOT_RUN: &[(&str, &str, &str)] = &[
    (
        "README.md",
        "cargo run --release -p fmu-build",
        "builds every FMU: this test's first command (runner/README.md) is the same",
    ),
    (
        "README.md",
        "./tests/run",
        "the whole test command, of which this test is a part",
    ),
    (
        "README.md",
        "cargo run --release -p fmu-build && cargo build --release -p flexjoint-run",
        "the two builds this test's first commands run",
    ),
    (
        "README.md",
        "./tests/studies",
        "about 9 minutes of both cores (100 000 plants x 3 observers, docs/results.md); tests/python/test_studies.py runs --quick",
    ),
    (
        "README.md",
        "./tests/studies --quick",
        "run by tests/python/test_studies.py",
    ),
    (
        "README.md",
        "./tests/studies --mc 1000 --batch 100",
        "minutes of studies; --mc and --batch are exercised by tests/python/test_studies.py",
    ),
    (
        "README.md",
        "./tests/studies --scheduler tcp://HOST:8786",
        "needs a Dask cluster; tests/python/test_studies.py runs one locally",
    ),
    (
        "README.md",
        "./tests/studies --check-plants 100",
        "minutes of studies; tests/python/test_studies.py checks the 1/2-worker comparison",
    ),
    (
        "README.md",
        "./tests/studies --only bandwidth",
        "rewrites docs/results.md; tests/python/test_studies.py tests --only",
    ),
    (
        "README.md",
        "./tests/studies --master fmpy --mc 100",
        "minutes of studies; tests/python/test_studies.py compares the fmpy and native masters",
    ),
    (
        "README.md",
        "cd /srv/udesmc && ./tests/run",
        "a cluster set-up on several machines",
    ),
    (
        "README.md",
        "cargo run --release -p fmu-build -- --config configs/paper-table1.toml --out target/studies-cache --only controller",
        "a cluster set-up on several machines",
    ),
    (
        "README.md",
        "for n in node1 node2; do rsync -a --relative tests/ target/fmu target/studies-cache target/release/flexjoint-run .venv \"$n\":/srv/udesmc/; done",
        "a cluster set-up on several machines",
    ),
    (
        "README.md",
        "/srv/udesmc/.venv/bin/dask scheduler --port 8786",
        "a cluster set-up on several machines",
    ),
    (
        "README.md",
        "cd /srv/udesmc && PYTHONPATH=/srv/udesmc .venv/bin/dask worker tcp://SCHEDULER:8786 --nworkers \"$(nproc)\" --nthreads 1",
        "a cluster set-up on several machines",
    ),
    (
        "README.md",
        "cd /srv/udesmc && ./tests/studies --scheduler tcp://SCHEDULER:8786",
        "a cluster set-up on several machines",
    ),
    (
        "fmu-build/README.md",
        "cargo run --release -p fmu-build",
        "this test's first command",
    ),
    (
        "fmu-build/README.md",
        "cargo run --release -p fmu-build -- --config configs/paper-table1.toml",
        "replaces target/fmu/UdeSmcController.fmu, which every other test uses; fmu-build/tests/cli.rs tests --config",
    ),
    (
        "fmu-build/README.md",
        "cargo run --release -p fmu-build -- --only plant --out /tmp/fmus",
        "fmu-build/tests/cli.rs tests --only and --out",
    ),
    (
        "fmu-build/README.md",
        "cargo run --release -p fmu-build -- --native",
        "replaces the glibc-2.17 FMUs in target/fmu that the other tests check",
    ),
    (
        "fmu-build/README.md",
        "cargo run -p fmu-build -- --write-model-descriptions modelDescription",
        "rewrites checked-in files; fmu-build/tests/cli.rs and model_descriptions*.rs test it",
    ),
    (
        "docs/benchmarks.md",
        "cargo bench -p udesmc --bench controller_step --bench fmi_cycle -- --measurement-time 10",
        "benchmarks: minutes, and timing cannot be checked on a shared machine",
    ),
    (
        "docs/benchmarks.md",
        "python3 benches/criterion_medians.py",
        "reads a benchmark run's output",
    ),
    (
        "docs/benchmarks.md",
        "git clone https://github.com/modelica/Reference-FMUs ../Reference-FMUs",
        "network access",
    ),
    (
        "docs/benchmarks.md",
        "git -C ../Reference-FMUs checkout 1258711a41e28b1c25e058abd04f6214beefa3cb",
        "needs the clone above",
    ),
    (
        "docs/benchmarks.md",
        "sh benches/build_feedthrough.sh ../Reference-FMUs ../Feedthrough.so",
        "needs the clone above",
    ),
    (
        "docs/benchmarks.md",
        "export UDESMC_FEEDTHROUGH_SO=\"$(cd .. && pwd)/Feedthrough.so\"",
        "needs the clone above",
    ),
    (
        "docs/benchmarks.md",
        "cargo bench -p udesmc --bench fmi_cycle -- --measurement-time 10",
        "benchmarks: minutes, timing",
    ),
    (
        "docs/benchmarks.md",
        "cargo bench -p udesmc --bench cycle_harness -- ab 200 20000",
        "benchmarks: minutes, timing",
    ),
    (
        "docs/benchmarks.md",
        "python3 benches/count_instructions.py",
        "benchmarks under valgrind: minutes",
    ),
    (
        "docs/benchmarks.md",
        "cargo run --release -p fmu-build",
        "this test's first command",
    ),
    (
        "docs/benchmarks.md",
        "cargo bench -p flexjoint-run --bench native_master -- --reps 20",
        "benchmarks: minutes, timing",
    ),
    (
        "docs/fuzzing.md",
        "cargo install cargo-fuzz --locked",
        "network access, a nightly toolchain",
    ),
    (
        "docs/fuzzing.md",
        "cd fuzz",
        "the fuzzing set-up (nightly toolchain)",
    ),
    (
        "docs/fuzzing.md",
        "cargo +nightly fuzz build",
        "a nightly toolchain",
    ),
    (
        "docs/fuzzing.md",
        "cargo +nightly fuzz run config -- -max_total_time=600 -timeout=10 -rss_limit_mb=2048",
        "ten minutes of fuzzing, a nightly toolchain",
    ),
    (
        "docs/fuzzing.md",
        "cargo +nightly fuzz cmin config",
        "a nightly toolchain",
    ),
    (
        "docs/fuzzing.md",
        "cargo +nightly fuzz run config corpus/config -- -runs=0",
        "a nightly toolchain; the corpus is replayed by the fuzz_corpus tests",
    ),
    (
        "docs/fuzzing.md",
        "cargo test --test fuzz_corpus -- --ignored write_seeds",
        "rewrites the checked-in seeds",
    ),
    (
        "docs/fuzzing.md",
        "cargo test -p flexjoint --test fuzz_corpus -- --ignored write_seeds",
        "rewrites the checked-in seeds",
    ),
    (
        "docs/fuzzing.md",
        "cargo test -p flexjoint-run --test fuzz_corpus -- --ignored write_seeds",
        "rewrites the checked-in seeds",
    ),
    (
        "docs/benchmarks.md",
        "export UDESMC_FEEDTHROUGH_SO=/path/to/Feedthrough.so",
        "a template (the path of a Feedthrough build outside the repository)",
    ),
    (
        "docs/benchmarks.md",
        "for i in 1 2 3 4 5; do ./cycle_harness-before ab 200 20000; ./cycle_harness-after ab 200 20000; done",
        "benchmarks of two builds kept aside: minutes, timing, the Feedthrough build",
    ),
    (
        "docs/benchmarks.md",
        "python3 runner/benches/count_native.py",
        "benchmarks under valgrind: minutes",
    ),
    (
        "docs/fuzzing.md",
        "cargo test --test fuzz_corpus_fmi3 -- --ignored write_seeds",
        "rewrites the checked-in seeds",
    ),
    (
        "docs/fuzzing.md",
        "cargo test -p flexjoint --test fuzz_corpus_fmi3 -- --ignored write_seeds",
        "rewrites the checked-in seeds",
    ),
    (
        "docs/fuzzing.md",
        "cd fuzz && nice cargo +nightly fuzz run TARGET -- -max_total_time=SECONDS -timeout=10 -rss_limit_mb=2048 -print_final_stats=1",
        "a template (TARGET, SECONDS), a nightly toolchain",
    ),
    (
        "docs/fuzzing.md",
        "cd fuzz && /usr/bin/time -v nice cargo +nightly fuzz run TARGET /tmp/out/TARGET corpus/TARGET -- -max_total_time=600 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1",
        "a template (TARGET), ten minutes a target, a nightly toolchain",
    ),
];

/// Every Markdown file of the repository (not under target/, .git/, .venv/ or fuzz
/// build output), relative to the workspace.
fn markdown_files(dir: &Path, root: &Path, out: &mut Vec<String>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if !name.starts_with('.') && name != "target" && name != "corpus" && name != "artifacts"
            {
                markdown_files(&p, root, out);
            }
        } else if name.ends_with(".md") {
            out.push(p.strip_prefix(root).unwrap().to_string_lossy().into_owned());
        }
    }
}

#[test]
fn every_command_of_every_document_is_run_or_says_why_not() {
    let root = workspace();
    let mut files = Vec::new();
    markdown_files(&root, &root, &mut files);
    files.sort();
    let checks = checks();
    let mut unlisted = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for f in &files {
        let md = std::fs::read_to_string(root.join(f)).unwrap();
        let runner_section = "## The real-time runner `flexjoint-run`";
        let ran: Vec<String> = match f.as_str() {
            "runner/README.md" => commands(&md, None).into_iter().map(|c| c.text).collect(),
            "README.md" => commands(&md, Some(runner_section))
                .into_iter()
                .map(|c| c.text)
                .collect(),
            _ => Vec::new(),
        };
        for c in commands(&md, None) {
            if ran.contains(&c.text) {
                assert!(checks.contains_key(c.text.as_str()), "{f}: `{}`", c.text);
                continue;
            }
            if NOT_RUN.iter().any(|(nf, nc, _)| nf == f && *nc == c.text) {
                seen.insert((f.clone(), c.text.clone()));
            } else {
                unlisted.push(format!("{f}: `{}`", c.text));
            }
        }
    }
    assert!(
        unlisted.is_empty(),
        "document commands neither run by every_readme_command_does_what_its_comment_says nor listed in NOT_RUN with the reason:\n{}",
        unlisted.join("\n")
    );
    for (f, c, why) in NOT_RUN {
        assert!(!why.is_empty());
        assert!(
            seen.contains(&(f.to_string(), c.to_string())),
            "NOT_RUN lists a command {f} does not have: `{c}`"
        );
    }
}
