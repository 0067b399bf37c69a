//! The stop paths under faults, through the real dlopen backend against the mock HIL:
//! the zero write failing once (retried) and always (the watchdog left armed, the card
//! left open), the stop signals, a closed stdout/stderr, a stall (skipped periods, no
//! catch-up burst), `hil_watchdog_clear` errors, the Q8-series digital expiration state,
//! and the `--max-current` check against `u_min` and `u_max`.

mod common;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// `ZERO_WRITE_ATTEMPTS` of the HIL backend.
const ATTEMPTS: usize = 5;

/// How a stop path is provoked: extra arguments, mock environment, an optional signal
/// sent once the loop runs, and the exit code of the path when the output is zeroed.
struct Path_ {
    name: &'static str,
    args: &'static [&'static str],
    env: &'static [(&'static str, &'static str)],
    signal: Option<i32>,
    code: i32,
}

const PATHS: &[Path_] = &[
    Path_ {
        name: "completed",
        args: &["--duration", "0.3"],
        env: &[],
        signal: None,
        code: 0,
    },
    Path_ {
        name: "current",
        args: &["--duration", "2", "--max-current", "0.05"],
        env: &[],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "link",
        args: &["--duration", "2"],
        env: &[("MOCK_HIL_LINK_BIAS", "200:1.6")],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "motor",
        args: &[
            "--duration",
            "2",
            "--motor-encoder-channel",
            "1",
            "--max-motor-angle",
            "0.05",
        ],
        env: &[],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "read",
        args: &["--duration", "2"],
        env: &[("MOCK_HIL_FAIL", "hil_read_encoder@120")],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "write",
        args: &["--duration", "2"],
        env: &[("MOCK_HIL_FAIL", "hil_write_analog@130")],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "reload",
        args: &["--duration", "2"],
        env: &[("MOCK_HIL_FAIL", "hil_watchdog_reload@140")],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "fmu",
        args: &["--duration", "2", "--inject-fmu-error-at", "150"],
        env: &[],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "nan",
        args: &["--duration", "2", "--inject-fmu-nan-at", "160"],
        env: &[],
        signal: None,
        code: 3,
    },
    Path_ {
        name: "overruns",
        args: &["--duration", "2", "--max-overruns", "3"],
        env: &[("MOCK_HIL_DELAY", "hil_read_encoder@100:3000")],
        signal: None,
        code: 3,
    },
    Path_ {
        // the 150th read stalls 30 ms: more than --max-skip 2 missed periods, a trip
        // (a stall of the loaded machine itself before it is the same path)
        name: "stall",
        args: &["--duration", "2", "--max-skip", "2"],
        env: &[("MOCK_HIL_STALL", "hil_read_encoder@150:30000")],
        signal: None,
        code: 3,
    },
    Path_ {
        // a panic in the loop after the period's write (the output energized), caught;
        // with RUST_BACKTRACE=1 the default panic hook took longer than the watchdog
        // timeout to print before the stop could zero the output (now held until after)
        name: "panic",
        args: &["--duration", "2", "--inject-panic-at", "170"],
        env: &[("RUST_BACKTRACE", "1")],
        signal: None,
        code: 1,
    },
    Path_ {
        name: "sigint",
        args: &[],
        env: &[],
        signal: Some(libc::SIGINT),
        code: 130,
    },
    Path_ {
        name: "sigterm",
        args: &[],
        env: &[],
        signal: Some(libc::SIGTERM),
        code: 143,
    },
    Path_ {
        name: "sighup",
        args: &[],
        env: &[],
        signal: Some(libc::SIGHUP),
        code: 129,
    },
    Path_ {
        name: "sigquit",
        args: &[],
        env: &[],
        signal: Some(libc::SIGQUIT),
        code: 131,
    },
];

fn wait_for_reloads(dir: &Path, n: usize, what: &str) {
    let t0 = Instant::now();
    while record(dir)
        .iter()
        .filter(|c| c.name == "hil_watchdog_reload")
        .count()
        < n
    {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{what}: the loop never ran"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn spawn(mut c: std::process::Command) -> Child {
    c.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn flexjoint-run")
}

/// Run one stop path with `MOCK_HIL_FAIL_ZERO` set (or not): `(code, stdout, stderr, dir)`.
fn run_path(
    p: &Path_,
    fail_zero: Option<&str>,
    tag: &str,
) -> (i32, String, String, std::path::PathBuf) {
    let dir = tmp(&format!("{tag}-{}", p.name));
    let mut c = hil_run(&dir, p.args);
    if !p.args.contains(&"--max-overruns") {
        c.args(["--max-overruns", "100000"]);
    }
    for (k, v) in p.env {
        c.env(k, v);
    }
    if let Some(z) = fail_zero {
        c.env("MOCK_HIL_FAIL_ZERO", z);
    }
    let child = spawn(c);
    if let Some(sig) = p.signal {
        wait_for_reloads(&dir, 50, p.name);
        // SAFETY: signalling our own child.
        unsafe { libc::kill(child.id() as i32, sig) };
    }
    let (code, out, err) = text(&child.wait_with_output().unwrap());
    (code, out, err, dir)
}

/// The calls after the last reload of the loop (the stop, and the tripping period's rest).
fn stop_calls(calls: &[Call]) -> Vec<Call> {
    let start = calls
        .iter()
        .rposition(|c| c.name == "hil_watchdog_reload" || c.name == "hil_watchdog_start")
        .unwrap();
    calls[start + 1..].to_vec()
}

fn zero_writes(calls: &[Call]) -> Vec<&Call> {
    calls
        .iter()
        .filter(|c| c.name == "hil_write_analog" && arg(c, "v") == Some("0"))
        .collect()
}

#[test]
fn zero_write_failing_once_is_retried_on_every_stop_path() {
    for p in PATHS {
        let (code, out, err, dir) = run_path(p, Some("once"), "zero-once");
        assert_eq!(code, p.code, "{}: exit code\n{out}\n{err}", p.name);
        let calls = record(&dir);
        let tail = stop_calls(&calls);
        let zw = zero_writes(&tail);
        assert_eq!(zw.len(), 2, "{}: {tail:?}", p.name);
        assert_ne!(
            zw[0].result, 0,
            "{}: the first zero write was to fail",
            p.name
        );
        assert_eq!(zw[1].result, 0, "{}: the retry succeeds", p.name);
        let names: Vec<&str> = tail.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            &names[names.len() - 2..],
            ["hil_watchdog_stop", "hil_close"],
            "{}: {names:?}",
            p.name
        );
        let st = hw_state(&dir);
        assert_eq!(
            (st["closed"].as_str(), st["output_v"].as_str()),
            ("1", "0"),
            "{}",
            p.name
        );
        let f = stop_text(&dir.join("log.csv"));
        assert!(f.contains("output zeroed (2 write(s))"), "{}: {f}", p.name);
        if p.name == "panic" {
            // the panic's message, held back during the stop, is printed after it
            assert!(err.contains("injected panic at period"), "{err}");
        }
    }
}

#[test]
fn zero_write_failing_always_leaves_the_watchdog_armed_on_every_stop_path() {
    for p in PATHS {
        let (code, out, err, dir) = run_path(p, Some("always"), "zero-always");
        // the output could not be zeroed: the safety-trip code, whatever the stop was
        assert_eq!(code, 3, "{}: exit code\n{out}\n{err}", p.name);
        assert!(
            err.contains("the output could NOT be zeroed")
                && err.contains("watchdog was left ARMED"),
            "{}: {err}",
            p.name
        );
        assert!(
            out.contains("stop: output NOT zeroed; watchdog left armed"),
            "{}: {out}",
            p.name
        );
        let calls = record(&dir);
        let tail = stop_calls(&calls);
        let zw = zero_writes(&tail);
        assert_eq!(zw.len(), ATTEMPTS, "{}: bounded retries {tail:?}", p.name);
        assert!(zw.iter().all(|c| c.result != 0), "{}", p.name);
        // never the watchdog stopped, never the card closed
        assert!(
            !calls
                .iter()
                .any(|c| c.name == "hil_watchdog_stop" || c.name == "hil_close"),
            "{}: {tail:?}",
            p.name
        );
        let st = hw_state(&dir);
        assert_eq!(st["open"], "1", "{}: {st:?}", p.name);
        assert_eq!(st["watchdog"], "armed", "{}: {st:?}", p.name);
        assert_eq!(st["expiration_v"], "0", "{}: {st:?}", p.name);
        assert_hw_safe(&dir, p.name);
        let f = stop_text(&dir.join("log.csv"));
        assert!(
            f.contains("output NOT zeroed") && f.contains("watchdog left armed"),
            "{}: {f}",
            p.name
        );
    }
}

#[test]
fn a_closed_stdout_and_stderr_neither_kill_nor_stop_the_run() {
    let dir = tmp("closed-stdout");
    let mut c = hil_run(&dir, &["--duration", "1.5", "--max-overruns", "100000"]);
    c.arg("--verbose");
    let mut child = spawn(c);
    wait_for_reloads(&dir, 100, "closed stdout");
    // the terminal goes away: both pipes closed by the reader
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{status:?}");
    let calls = record(&dir);
    let reloads = calls
        .iter()
        .filter(|c| c.name == "hil_watchdog_reload")
        .count();
    let (names, rows) = csv(&dir.join("log.csv"));
    let is = names.iter().position(|n| n == "skipped").unwrap();
    let last = rows.last().unwrap();
    assert_eq!(reloads, rows.len(), "one reload per logged period");
    assert!(
        last[0] + last[is] * 1e-3 > 1.0,
        "the loop ran on to the end: {last:?}"
    );
    let st = hw_state(&dir);
    assert_eq!((st["closed"].as_str(), st["output_v"].as_str()), ("1", "0"));
    assert!(stop_text(&dir.join("log.csv")).contains("completed"));
}

/// A HIL mock run with the `at`-th read stalled by `us`: (exit code, log names, log
/// rows, stdout and stderr, its folder).
fn stalled_run(
    name: &str,
    at: usize,
    us: u32,
    extra: &[&str],
) -> (i32, Vec<String>, Vec<Vec<f64>>, String, std::path::PathBuf) {
    let dir = tmp(name);
    let mut args = vec!["--duration", "1", "--max-overruns", "1000"];
    args.extend_from_slice(extra);
    let mut c = hil_run_rt(&dir, &args);
    c.env("MOCK_HIL_STALL", format!("hil_read_encoder@{at}:{us}"));
    let (code, out, err) = {
        let _rt = rt_lock();
        text(&output(c))
    };
    let (names, rows) = csv(&dir.join("log.csv"));
    (code, names, rows, format!("{out}\n{err}"), dir)
}

/// For each logged period, the read the loop used: its number among the
/// `hil_read_encoder` calls (from 1) and the mock's clock when it latched the sample (s).
/// The used reads are those followed by a command write: a read dropped after it
/// stalled past the next deadline is followed by another read.
fn reads_used(dir: &Path) -> Vec<(usize, f64)> {
    let mut used = Vec::new();
    let mut last = None;
    let mut n = 0;
    for c in record(dir) {
        match c.name.as_str() {
            "hil_read_encoder" => {
                n += 1;
                last = arg(&c, "t").map(|t| (n, t.parse::<f64>().unwrap()));
            }
            "hil_write_analog" => used.extend(last.take()),
            _ => {}
        }
    }
    used
}

#[test]
fn a_short_stall_skips_the_missed_periods_instead_of_a_catch_up_burst() {
    // the command repeats a 3-period pattern here (its changes +0.018, -0.016, +0.000 A
    // before the stall), and the change across a stall depends on where in it the stall
    // falls (0.02, 0.06 and 0.10 A measured): stall each of three consecutive reads
    for at in [300, 301, 302] {
        short_stall(at);
    }
}

/// The `at`-th read takes 2.5 ms: its sample is 2.5 periods late, so it is dropped, the
/// (at least) two periods missed are skipped and the sensors read again.
fn short_stall(at: usize) {
    // --max-skip 40: this shared machine stalls on its own by up to ~5 ms under load
    // (CI saw a 4-period trip at period 675 with the default 2), which must not end the
    // run before its checks; skipping is the same code whatever the limit.
    let (code, names, rows, out, dir) = stalled_run(
        &format!("stall-short-{at}"),
        at,
        2500,
        &["--max-skip", "40"],
    );
    assert_eq!(code, 0, "{out}");
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (it, iu, ilate, iread, iskip) = (
        col("t"),
        col("u"),
        col("late_ns"),
        col("read_ns"),
        col("skipped"),
    );
    let h = 1e-3;
    // every sample was latched less than one period after its label t, by the mock's
    // clock: the stalled read latched its sample 2.5 ms late, so the loop must have
    // dropped it, skipped the periods it missed and read again
    let used = reads_used(&dir);
    assert_eq!(used.len(), rows.len(), "one read used per logged period");
    assert!(
        used.iter().all(|&(n, _)| n != at),
        "the stalled read's sample was used"
    );
    let off: Vec<f64> = used.iter().zip(&rows).map(|(u, r)| u.1 - r[it]).collect();
    let first = off.iter().copied().fold(f64::INFINITY, f64::min);
    for (o, r) in off.iter().zip(&rows) {
        assert!(
            o - first < h,
            "a sample latched {:.0} us after its label: {r:?}",
            (o - first) * 1e6
        );
    }
    // and the log says when: between late_ns and late_ns + read_ns after t, less than
    // one period (one offset of the clocks fits every row; the record has microseconds)
    let lo = off
        .iter()
        .zip(&rows)
        .map(|(o, r)| o - (r[ilate] + r[iread]) * 1e-9)
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = off
        .iter()
        .zip(&rows)
        .map(|(o, r)| o - r[ilate] * 1e-9)
        .fold(f64::INFINITY, f64::min);
    assert!(
        lo <= hi + 2e-6,
        "late_ns/read_ns disagree with the mock's clock by {:.1} us",
        (lo - hi) * 1e6
    );
    for r in &rows {
        assert!(
            r[ilate] + r[iread] < 1e6,
            "a sample up to {} us late: {r:?}",
            (r[ilate] + r[iread]) / 1e3
        );
    }
    // consecutive samples are (1 + skipped) periods apart, and the FMU was stepped so
    // (a mismatch of FMU time and t would have made fmi2DoStep fail)
    for w in rows.windows(2) {
        let gap = (w[1][it] - w[0][it]) / h;
        assert!(
            (gap - (1.0 + w[1][iskip])).abs() < 1e-6,
            "{:?} -> {:?}",
            w[0],
            w[1]
        );
    }
    // the first sample after the stall: the one of the read after the stalled one,
    // after at least the 2 periods the 2.5 ms missed (more if the machine added its own)
    let stall = used
        .iter()
        .position(|&(n, _)| n > at)
        .unwrap_or_else(|| panic!("no read after the stalled one\n{out}"));
    assert!(rows[stall][iskip] >= 2.0, "{:?}", rows[stall]);
    let (p, skipped_all) = periods_and_skipped(&out);
    assert_eq!(
        (p + skipped_all, p as usize),
        (1000, rows.len()),
        "every period ran or was skipped"
    );
    // the command stays bounded by what one late sample justifies: over the periods
    // from the last sample before the stall to the third after it, with m periods
    // skipped in all, the command changes in no transition more than it can in 1 + m
    // normal ones: transitions between on-time samples before the stall, none of them
    // within 3 periods after a skip (a stall of the loaded machine itself is one too)
    let du = |i: usize| (rows[i + 1][iu] - rows[i][iu]).abs();
    let normal = (50..stall - 1)
        .filter(|&i| rows[i - 3..=i + 1].iter().all(|r| r[iskip] == 0.0))
        .map(du)
        .fold(0.0, f64::max);
    let across = (stall - 1..stall + 3).map(du).fold(0.0, f64::max);
    let m: f64 = rows[stall..stall + 4].iter().map(|r| r[iskip]).sum();
    eprintln!(
        "short stall at read {at}: max |du| across {across:.4} A ({m} skipped), between normal samples {normal:.4} A"
    );
    assert!(
        across <= (1.0 + m) * normal,
        "|du| {across} A across the stall ({m} skipped), {normal} A per normal period"
    );
    assert!(out.contains("skipped periods:"), "{out}");
}

#[test]
fn a_long_stall_trips_instead_of_a_catch_up_burst() {
    // the 300th read takes 50 ms: its sample is 50 periods late, and the 49 or more
    // missed periods > --max-skip 20: a safety trip at that read
    // (20, not the default 2: a stall of the shared machine itself, up to ~5 ms, must
    // not trip the run before the injected one)
    let (code, names, rows, out, dir) =
        stalled_run("stall-long", 300, 50_000, &["--max-skip", "20"]);
    assert_eq!(code, 3, "{out}");
    assert!(
        out.contains("stall: ")
            && out.contains("periods missed (> --max-skip 20)")
            && out.contains("a sensor read took 5"),
        "{out}"
    );
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (iu, ilate, istop, iskip) = (col("u"), col("late_ns"), col("stop"), col("skipped"));
    let last = rows.last().unwrap();
    assert_eq!(last[istop], 1.0, "the tripping period is logged: {last:?}");
    assert!(last[iskip] >= 45.0 && last[iu].is_nan(), "{last:?}");
    // no sample ran late, no burst: the command never left its normal range
    let before = rows[..rows.len() - 2]
        .iter()
        .map(|r| r[iu].abs())
        .fold(0.0, f64::max);
    for r in &rows[..rows.len() - 1] {
        assert!(r[ilate] < 1e6, "{r:?}");
    }
    assert!(before < 0.9, "{before}");
    let st = hw_state(&dir);
    assert_eq!((st["closed"].as_str(), st["output_v"].as_str()), ("1", "0"));
    // with a larger --max-skip the same stall is skipped: every sample still on time
    let (code, names, rows, out, _) =
        stalled_run("stall-long-skip", 300, 50_000, &["--max-skip", "100"]);
    assert_eq!(code, 0, "{out}");
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (ilate, iread) = (col("late_ns"), col("read_ns"));
    assert!(rows.iter().all(|r| r[ilate] + r[iread] < 1e6));
}

#[test]
fn watchdog_clear_errors_other_than_cannot_be_cleared_are_errors() {
    let dir = tmp("clear-error");
    let mut c = hil_run(&dir, &["--duration", "0.2"]);
    c.env("MOCK_HIL_FAIL", "hil_watchdog_clear@1");
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(
        err.contains("hil_watchdog_clear failed with error -17"),
        "{err}"
    );
    let names: Vec<String> = record(&dir).into_iter().map(|c| c.name).collect();
    assert!(
        !names.iter().any(|n| n == "hil_watchdog_start"),
        "{names:?}"
    );
    assert_eq!(
        names.last().map(String::as_str),
        Some("hil_close"),
        "{names:?}"
    );
    // QERR_HIL_WATCHDOG_CLEAR (-599) is what Quanser's generated code tolerates
    let dir = tmp("clear-599");
    let mut c = hil_run(&dir, &["--duration", "0.2", "--max-overruns", "1000"]);
    c.env("MOCK_HIL_CLEAR_RESULT", "-599");
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
}

#[test]
fn q8_series_cards_get_a_tristate_digital_expiration_state() {
    let names = |dir: &Path| -> Vec<Call> { record(dir) };
    // q8_usb (the default): channels 0-7, checked in hil_mock.rs's start sequence; q8: 0-31
    let dir = tmp("q8");
    let (code, out, err) = text(&output(hil_run(
        &dir,
        &[
            "--duration",
            "0.05",
            "--card",
            "q8",
            "--max-overruns",
            "1000",
        ],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    let d = names(&dir)
        .into_iter()
        .find(|c| c.name == "hil_watchdog_set_digital_expiration_state")
        .unwrap();
    assert_eq!(arg(&d, "ch").unwrap().split(',').count(), 32);
    assert_eq!(hw_state(&dir)["digital_tristate"].split(',').count(), 32);
    // another card: no digital expiration call
    let dir = tmp("q2");
    let (code, out, err) = text(&output(hil_run(
        &dir,
        &[
            "--duration",
            "0.05",
            "--card",
            "q2_usb",
            "--max-overruns",
            "1000",
        ],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        !names(&dir)
            .iter()
            .any(|c| c.name == "hil_watchdog_set_digital_expiration_state")
    );
    // a Q8-series name the runner does not know: refused before the card is opened
    let dir = tmp("q8x");
    let (code, _, err) = text(&output(hil_run(
        &dir,
        &["--duration", "0.05", "--card", "q8_series"],
    )));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--digital-expiration-channels"), "{err}");
    assert!(names(&dir).is_empty());
    // ... unless the channels are given
    let dir = tmp("q8x-list");
    let (code, out, err) = text(&output(hil_run(
        &dir,
        &[
            "--duration",
            "0.05",
            "--card",
            "q8_series",
            "--digital-expiration-channels",
            "0,3",
            "--max-overruns",
            "1000",
        ],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    let d = names(&dir)
        .into_iter()
        .find(|c| c.name == "hil_watchdog_set_digital_expiration_state")
        .unwrap();
    assert_eq!(
        (arg(&d, "ch"), arg(&d, "states")),
        (Some("0,3"), Some("2,2"))
    );
}

#[test]
fn max_current_is_checked_against_u_min_and_u_max() {
    let dir = tmp("umin");
    for (set, name) in [("u_min=-3", "u_min = -3"), ("u_max=3", "u_max = 3")] {
        let mut c = runner();
        c.arg("--fmu")
            .arg(controller_fmu())
            .args([
                "--fast",
                "--duration",
                "0.01",
                "--quiet",
                "--max-current",
                "1",
                "--set",
                set,
                "--log",
            ])
            .arg(dir.join("log.csv"));
        let (code, out, err) = text(&output(c));
        assert_eq!(code, 0, "{out}\n{err}");
        assert!(
            err.contains(&format!("the FMU's {name} A exceeds --max-current 1 A")),
            "{set}: {err}"
        );
    }
}

#[test]
fn a_failed_start_sequence_with_the_zero_write_failing_closes_and_says_so() {
    // hil_set_encoder_counts fails: the start sequence stops before hil_watchdog_start,
    // so no watchdog guards the output; the stop's zero writes (the 2nd and later
    // hil_write_analog: the 1st is the start sequence's own) fail once / always.
    for (fail_writes, code, zeroed) in [
        ("hil_write_analog@2", 1, true),
        ("hil_write_analog@2+", 3, false),
    ] {
        let dir = tmp(&format!("start-fail-{code}"));
        let mut c = hil_run(&dir, &["--duration", "1"]);
        c.env(
            "MOCK_HIL_FAIL",
            format!("hil_set_encoder_counts@1,{fail_writes}"),
        );
        let (got, out, err) = text(&output(c));
        assert_eq!(got, code, "{fail_writes}: exit code\n{out}\n{err}");
        assert!(err.contains("hil_set_encoder_counts"), "{err}");
        let calls = record(&dir);
        let names: Vec<&str> = calls.iter().map(|c| c.name.as_str()).collect();
        assert!(!names.contains(&"hil_watchdog_start"), "{names:?}");
        assert!(!names.contains(&"hil_watchdog_stop"), "{names:?}");
        // the card is closed: with no watchdog armed there is nothing to keep it open for
        assert_eq!(names.last(), Some(&"hil_close"), "{names:?}");
        // every write is a 0 V one here (the loop never ran); injected failures record no value
        let zw: Vec<&Call> = calls
            .iter()
            .filter(|c| c.name == "hil_write_analog")
            .collect();
        let st = hw_state(&dir);
        assert_eq!(st["closed"], "1", "{st:?}");
        let f = stop_text(&dir.join("log.csv"));
        assert!(f.contains("error: starting hil"), "{f}");
        if zeroed {
            assert_eq!(zw.len(), 3, "start, failed stop, retried stop: {zw:?}");
            assert!(f.contains("output zeroed (2 write(s))"), "{f}");
            assert!(!err.contains("DANGER"), "{err}");
        } else {
            assert_eq!(zw.len(), 1 + ATTEMPTS, "{zw:?}");
            assert!(
                f.contains(&format!("output NOT zeroed ({ATTEMPTS} attempts)")),
                "{f}"
            );
            assert!(
                err.contains("could NOT be zeroed")
                    && err.contains("no watchdog was armed: switch the amplifier off"),
                "{err}"
            );
            assert!(out.contains("stop: output NOT zeroed"), "{out}");
            // the last successful write was the start sequence's 0 V
            assert_eq!(st["output_v"], "0", "{st:?}");
        }
    }
}

#[test]
fn an_expired_watchdog_trips_and_leaves_the_output_at_its_expiration_state() {
    // the 200th reload stalls 150 ms, past the 0.1 s watchdog timeout: the card's
    // watchdog expires (output to its 0 V expiration state), the reload returns 0,
    // the zero writes are refused (an expired watchdog refuses writes until cleared)
    let dir = tmp("expired");
    let mut c = hil_run(&dir, &["--duration", "2", "--max-overruns", "100000"]);
    c.env("MOCK_HIL_STALL", "hil_watchdog_reload@200:150000");
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 3, "{out}\n{err}");
    // (a stall of the loaded machine itself past the timeout expires it earlier, at a
    // write, which the expired watchdog refuses: the same path)
    assert!(
        err.contains("the hardware watchdog expired")
            || err.contains("hil_write_analog failed with error -19"),
        "{err}"
    );
    let st = hw_state(&dir);
    assert_eq!(
        (st["watchdog"].as_str(), st["output_v"].as_str()),
        ("expired", "0"),
        "{st:?}"
    );
    assert_hw_safe(&dir, "expired");
    let calls = record(&dir);
    assert_eq!(zero_writes(&stop_calls(&calls)).len(), ATTEMPTS);
    assert!(
        !calls
            .iter()
            .any(|c| c.name == "hil_watchdog_stop" || c.name == "hil_close")
    );
    let (names, rows) = csv(&dir.join("log.csv"));
    let istop = names.iter().position(|n| n == "stop").unwrap();
    assert_eq!(
        rows.last().unwrap()[istop],
        1.0,
        "the tripping period is logged"
    );
    let f = stop_text(&dir.join("log.csv"));
    assert!(
        f.contains("SAFETY TRIP: I/O error") && f.contains("watchdog left armed"),
        "{f}"
    );
    if err.contains("the hardware watchdog expired") {
        // the card said so at a reload: the output is known to be at 0 V, so the
        // message says that instead of a DANGER about an output left energized
        assert!(
            err.contains("had already expired") && !err.contains("DANGER"),
            "{err}"
        );
        assert!(f.contains("watchdog expired"), "{f}");
    }
}

/// `flexjoint-run check` on the mock: `(code, stdout, stderr, dir)`.
fn check_run(
    tag: &str,
    env: &[(&str, &str)],
    signal: Option<i32>,
) -> (i32, String, String, std::path::PathBuf) {
    let dir = tmp(tag);
    let mut c = runner();
    c.arg("check")
        .args([
            "--backend",
            "hil",
            "--volts-per-amp",
            "1.0",
            "--no-rt",
            "--hil-lib",
        ])
        .arg(mock_hil())
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .env("MOCK_HIL_STATE", dir.join("state.txt"));
    if signal.is_none() {
        c.args(["--duration", "0.5"]);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    let child = spawn(c);
    if let Some(sig) = signal {
        wait_for_reloads(&dir, 50, tag);
        // SAFETY: signalling our own child.
        unsafe { libc::kill(child.id() as i32, sig) };
    }
    let (code, out, err) = text(&child.wait_with_output().unwrap());
    (code, out, err, dir)
}

/// A wiring-check stop path: name, mock environment, signal, exit code when zeroed.
type CheckPath = (
    &'static str,
    &'static [(&'static str, &'static str)],
    Option<i32>,
    i32,
);

#[test]
fn check_stop_paths_with_the_zero_write_failing_once_and_always() {
    // the wiring check writes 0 V every period right after its read; with
    // MOCK_HIL_FAIL_ZERO_UNREAD only the stop's zero writes (after the last reload, or
    // after a failed call) fail. Paths: completed, SIGHUP, an I/O error (a read fails).
    let paths: [CheckPath; 3] = [
        ("completed", &[], None, 0),
        ("sighup", &[], Some(libc::SIGHUP), 129),
        (
            "read",
            &[("MOCK_HIL_FAIL", "hil_read_encoder@120")],
            None,
            3,
        ),
    ];
    for (name, env, signal, path_code) in paths {
        for mode in ["once", "always"] {
            let tag = format!("check-{name}-{mode}");
            let mut env = env.to_vec();
            env.push(("MOCK_HIL_FAIL_ZERO", mode));
            env.push(("MOCK_HIL_FAIL_ZERO_UNREAD", "1"));
            let (code, out, err, dir) = check_run(&tag, &env, signal);
            let calls = record(&dir);
            let tail = stop_calls(&calls);
            let zw = zero_writes(&tail);
            let names: Vec<&str> = calls.iter().map(|c| c.name.as_str()).collect();
            if mode == "once" {
                assert_eq!(code, path_code, "{tag}\n{out}\n{err}");
                assert_eq!(zw.len(), 2, "{tag}: {tail:?}");
                assert!(zw[0].result != 0 && zw[1].result == 0, "{tag}: {zw:?}");
                assert_eq!(
                    &names[names.len() - 2..],
                    ["hil_watchdog_stop", "hil_close"],
                    "{tag}"
                );
                let st = hw_state(&dir);
                assert_eq!(
                    (st["closed"].as_str(), st["output_v"].as_str()),
                    ("1", "0"),
                    "{tag}"
                );
            } else {
                assert_eq!(code, 3, "{tag}\n{out}\n{err}");
                assert_eq!(zw.len(), ATTEMPTS, "{tag}: {tail:?}");
                assert!(
                    !names.contains(&"hil_watchdog_stop") && !names.contains(&"hil_close"),
                    "{tag}: {tail:?}"
                );
                let st = hw_state(&dir);
                assert_eq!(
                    (
                        st["open"].as_str(),
                        st["watchdog"].as_str(),
                        st["expiration_v"].as_str()
                    ),
                    ("1", "armed", "0"),
                    "{tag}: {st:?}"
                );
                assert!(err.contains("watchdog was left ARMED"), "{tag}: {err}");
            }
        }
    }
}

#[test]
fn a_terminal_that_goes_away_drops_the_status_line_and_the_run_goes_on() {
    // stdout and stderr on a pseudo-terminal, so the live status line is drawn (no
    // --quiet); the terminal then goes away (its master side closed: every further
    // write fails with EIO). The run must complete, zero the output and log.
    let dir = tmp("pty");
    let (mut master, mut slave) = (-1, -1);
    // SAFETY: valid out pointers; no name, termios or window size.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(r, 0, "openpty: {}", std::io::Error::last_os_error());
    use std::os::fd::{FromRawFd, OwnedFd};
    // SAFETY: fresh descriptors owned here; each is handed over once.
    let (out_fd, err_fd) = unsafe {
        (
            OwnedFd::from_raw_fd(slave),
            OwnedFd::from_raw_fd(libc::dup(slave)),
        )
    };
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args([
            "--backend",
            "hil",
            "--volts-per-amp",
            "1.0",
            "--no-rt",
            "--hil-lib",
        ])
        .arg(mock_hil())
        .arg("--log")
        .arg(dir.join("log.csv"))
        .args([
            "--duration",
            "1.5",
            "--max-overruns",
            "100000",
            "--max-skip",
            "100000",
        ])
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .env("MOCK_HIL_STATE", dir.join("state.txt"))
        .stdin(Stdio::null())
        .stdout(Stdio::from(out_fd))
        .stderr(Stdio::from(err_fd));
    let mut child = c.spawn().expect("spawn flexjoint-run");
    drop(c); // the parent's copies of the slave side
    // read the terminal until a status line was drawn, then make the terminal go away
    // SAFETY: the master descriptor is owned here.
    let mut m = unsafe { std::fs::File::from_raw_fd(master) };
    let mut seen = Vec::new();
    let t0 = Instant::now();
    while !String::from_utf8_lossy(&seen).contains("\r") {
        let mut buf = [0u8; 4096];
        use std::io::Read;
        let n = m.read(&mut buf).unwrap_or(0);
        seen.extend_from_slice(&buf[..n]);
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no status line: {seen:?}"
        );
    }
    wait_for_reloads(&dir, 200, "pty");
    drop(m);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{status:?}");
    let st = hw_state(&dir);
    assert_eq!((st["closed"].as_str(), st["output_v"].as_str()), ("1", "0"));
    // every period of the duration ran or was skipped after a stall: the summary's
    // counts (the log's `skipped` column misses a stall that outlasts the duration, as
    // the run's last periods on a loaded machine: 1497 and 1498 were seen)
    let s = summary(&dir.join("log.csv"))
        .summary
        .expect("the run's statistics");
    assert_eq!(s.periods, csv(&dir.join("log.csv")).1.len() as u64);
    assert_eq!(
        s.periods + s.skipped_periods,
        1500,
        "the loop ran on to the end"
    );
    assert!(stop_text(&dir.join("log.csv")).contains("completed; output zeroed"));
}
