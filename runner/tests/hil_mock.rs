//! The real dlopen HIL backend against the mock `libhil.so`: the start/stop sequence,
//! the watchdog reload every period, zero output written last on every stop path,
//! and closed-loop tracking at 1 kHz with encoder quantization.

mod common;

use std::time::{Duration, Instant};

use common::*;

/// The start sequence of Quanser's generated controllers (for the default q8_usb card,
/// with the Q8-series digital expiration state).
const START: [&str; 10] = [
    "hil_open",
    "hil_set_card_specific_options",
    "hil_watchdog_clear",
    "hil_set_analog_output_ranges",
    "hil_write_analog",
    "hil_watchdog_set_analog_expiration_state",
    "hil_watchdog_set_digital_expiration_state",
    "hil_set_encoder_quadrature_mode",
    "hil_set_encoder_counts",
    "hil_watchdog_start",
];

const STOP: [&str; 3] = ["hil_write_analog", "hil_watchdog_stop", "hil_close"];

/// The record starts with the start sequence (zero outputs, 4X, counts reset) and
/// ends with the stop sequence, whose write is 0 V and is the last analog write.
fn assert_start_and_stop(calls: &[Call], what: &str) {
    assert!(calls.len() >= START.len() + STOP.len(), "{what}: {calls:?}");
    let names: Vec<&str> = calls.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(&names[..START.len()], &START, "{what}: start sequence");
    for c in &calls[..START.len()] {
        assert_eq!(c.result, 0, "{what}: {c:?}");
    }
    assert_eq!(arg(&calls[3], "min"), Some("-10"), "{what}");
    assert_eq!(arg(&calls[3], "max"), Some("10"), "{what}");
    assert_eq!(arg(&calls[4], "v"), Some("0"), "{what}: initial output");
    assert_eq!(
        arg(&calls[5], "v"),
        Some("0"),
        "{what}: watchdog expiration state"
    );
    let all = |c: &Call, k: &str, v: &str| arg(c, k).is_some_and(|s| s.split(',').all(|x| x == v));
    // Q8-USB: its 8 digital channels go tristate with the 0 V analog expiration state
    assert_eq!(arg(&calls[6], "ch"), Some("0,1,2,3,4,5,6,7"), "{what}");
    assert!(
        all(&calls[6], "states", "2"),
        "{what}: tristate {:?}",
        calls[6]
    );
    assert!(
        all(&calls[7], "modes", "4"),
        "{what}: 4X quadrature {:?}",
        calls[7]
    );
    assert!(
        all(&calls[8], "counts", "0"),
        "{what}: counts reset {:?}",
        calls[8]
    );
    let tail = &calls[calls.len() - STOP.len()..];
    let tail_names: Vec<&str> = tail.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(tail_names, STOP, "{what}: stop sequence");
    assert_eq!(arg(&tail[0], "v"), Some("0"), "{what}: final output");
    assert_eq!(tail[0].result, 0, "{what}: final zero write succeeded");
    let last_write = calls
        .iter()
        .rposition(|c| c.name == "hil_write_analog")
        .unwrap();
    assert_eq!(
        last_write,
        calls.len() - 3,
        "{what}: zero is the last analog write"
    );
    // nothing after the close
    assert_eq!(calls.last().unwrap().name, "hil_close");
}

/// Every period between start and stop is read, write, reload (read more than once
/// when a read stalled past the next deadline: its sample dropped); returns the periods.
fn assert_periods(calls: &[Call], what: &str, complete: bool) -> usize {
    let body = &calls[START.len()..calls.len() - STOP.len()];
    let reads = |from: usize| {
        body[from..]
            .iter()
            .take_while(|c| c.name == "hil_read_encoder")
            .count()
    };
    let mut n = 0;
    let mut i = 0;
    loop {
        let r = reads(i);
        let names: Vec<&str> = body[i + r..(i + r + 2).min(body.len())]
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        if r == 0 || names != ["hil_write_analog", "hil_watchdog_reload"] {
            break;
        }
        if body[i + r + 1].result != 1 {
            // a failed reload can only be the tripping (last) period
            assert!(
                !complete && i + r + 2 == body.len(),
                "{what}: reload {:?}",
                body[i + r + 1]
            );
            i += r + 2;
            break;
        }
        n += 1;
        i += r + 2;
    }
    if complete {
        assert_eq!(i, body.len(), "{what}: unexpected calls {:?}", &body[i..]);
    } else {
        // the tripping period: its calls up to the failure, reads and at most a write
        let r = reads(i);
        let rest = &body[i + r..];
        assert!(
            rest.is_empty() || (rest.len() == 1 && rest[0].name == "hil_write_analog"),
            "{what}: {:?}",
            &body[i..]
        );
    }
    n
}

/// A run refused before the card is opened leaves no call in the mock's record.
fn assert_card_untouched(dir: &std::path::Path) {
    let record = dir.join("record.txt");
    assert!(
        !record.exists() || std::fs::read_to_string(&record).unwrap().is_empty(),
        "the card must not be touched"
    );
}

#[test]
fn completed_run_sequence_and_watchdog_every_period() {
    let dir = tmp("seq");
    let o = output(hil_run(
        &dir,
        &["--duration", "0.3", "--max-overruns", "1000"],
    ));
    let (code, out, err) = text(&o);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("stop: completed"), "{out}");
    let calls = record(&dir);
    assert_start_and_stop(&calls, "completed");
    let periods = assert_periods(&calls, "completed", true);
    // every period ran, or was skipped after a stall (the machine is shared)
    let (_, rows) = csv(&dir.join("log.csv"));
    let (p, skipped) = periods_and_skipped(&out);
    assert_eq!((p + skipped, p as usize), (300, periods), "periods");
    assert_eq!(rows.len(), periods);
    let reloads = calls
        .iter()
        .filter(|c| c.name == "hil_watchdog_reload")
        .count();
    assert_eq!(reloads, periods, "one reload per period");
    let (names, rows) = csv(&dir.join("log.csv"));
    assert_eq!(rows.len(), periods);
    for n in [
        "t", "y", "u", "u_m", "y_m", "x_hat[1]", "e_hat[1]", "sigma", "late_ns",
    ] {
        assert!(names.iter().any(|x| x == n), "log column {n}: {names:?}");
    }
    assert!(out.contains("RMS model-following error"), "{out}");
    assert!(out.contains("p50/p99/max"), "{out}");
}

fn trip(name: &str, extra: &[&str], env: &[(&str, &str)], expect: &str) {
    let dir = tmp(name);
    let mut c = hil_run(&dir, extra);
    for (k, v) in env {
        c.env(k, v);
    }
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 3, "{name}: exit code\n{out}\n{err}");
    assert!(err.contains(expect), "{name}: `{expect}` not in\n{err}");
    assert!(out.contains("SAFETY TRIP"), "{name}: {out}");
    let calls = record(&dir);
    assert_start_and_stop(&calls, name);
    assert_periods(&calls, name, false);
    assert!(dir.join("log.csv").is_file(), "{name}: log written");
    // the tripping period is the log's last row, marked, and the reason is in the log
    let (names, rows) = csv(&dir.join("log.csv"));
    let istop = names.iter().position(|n| n == "stop").unwrap();
    let last = rows.last().unwrap();
    assert_eq!(
        last[istop], 1.0,
        "{name}: tripping period not marked: {last:?}"
    );
    assert!(
        rows[..rows.len() - 1].iter().all(|r| r[istop] == 0.0),
        "{name}: only the last row trips"
    );
    let f = stop_text(&dir.join("log.csv"));
    assert!(
        f.contains("SAFETY TRIP") && f.contains(expect),
        "{name}: {f}"
    );
    assert!(f.contains("output zeroed"), "{name}: {f}");
    let st = hw_state(&dir);
    assert_eq!(st["closed"], "1", "{name}: {st:?}");
    assert_eq!(st["output_v"], "0", "{name}: {st:?}");
}

#[test]
fn current_limit_trip_zeroes_the_output() {
    trip(
        "current",
        &["--max-current", "0.05", "--duration", "2"],
        &[],
        "current limit",
    );
}

#[test]
fn link_angle_trip_zeroes_the_output() {
    // the link reads 1.6 rad more from the 200th sample on (someone pushes it)
    trip(
        "link",
        &["--duration", "2", "--max-overruns", "1000"],
        &[("MOCK_HIL_LINK_BIAS", "200:1.6")],
        "link angle limit",
    );
}

#[test]
fn motor_angle_trip_zeroes_the_output() {
    trip(
        "motor",
        &[
            "--duration",
            "2",
            "--motor-encoder-channel",
            "1",
            "--max-motor-angle",
            "0.05",
            "--max-overruns",
            "1000",
        ],
        &[],
        "motor angle limit",
    );
}

#[test]
fn fmu_error_trip_zeroes_the_output() {
    trip(
        "fmu",
        &[
            "--duration",
            "2",
            "--inject-fmu-error-at",
            "150",
            "--max-overruns",
            "1000",
        ],
        &[],
        "FMU error",
    );
}

#[test]
fn io_error_trips_zero_the_output() {
    for f in [
        "hil_read_encoder@120",
        "hil_write_analog@130",
        "hil_watchdog_reload@140",
    ] {
        trip(
            &format!("io-{}", f.split('@').next().unwrap()),
            &["--duration", "2", "--max-overruns", "1000"],
            &[("MOCK_HIL_FAIL", f)],
            "injected failure",
        );
    }
}

#[test]
fn overruns_trip_zeroes_the_output() {
    // from the 100th read on, every read takes 3 ms (> the 1 ms period). Each such read
    // ends two periods or more after its deadline, so from then on the loop stays in
    // its read and every read counts: 10 of them trip 30 ms later (well inside the
    // 0.1 s watchdog, which no period reloads meanwhile), whatever the machine's load.
    // (With --max-overruns 3, stalls of a loaded machine before the 100th read reached
    // 3 consecutive overruns first: the trip was then a late period's, not the reads'.)
    trip(
        "overrun",
        &["--duration", "2", "--max-overruns", "10"],
        &[("MOCK_HIL_DELAY", "hil_read_encoder@100:3000")],
        // each such read is dropped (its sample latched a period or more late) and
        // counts as an overrun: the reads themselves trip, not a late command
        "10 consecutive overruns (--max-overruns 10): the sensor read of period",
    );
}

fn signal_stop(sig: i32, code: i32, name: &str) {
    let dir = tmp(name);
    let mut c = hil_run(&dir, &["--max-overruns", "100000"]);
    c.stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = c.spawn().unwrap();
    // wait until the loop runs (reloads in the record)
    let t0 = Instant::now();
    loop {
        let n = record(&dir)
            .iter()
            .filter(|c| c.name == "hil_watchdog_reload")
            .count();
        if n >= 50 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{name}: loop never ran"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, sig) };
    let o = child.wait_with_output().unwrap();
    let (c, out, err) = text(&o);
    assert_eq!(c, code, "{name}: exit code\n{out}\n{err}");
    let calls = record(&dir);
    assert_start_and_stop(&calls, name);
    assert_periods(&calls, name, true);
    let f = stop_text(&dir.join("log.csv"));
    assert!(
        f.contains(name_of(sig)) && f.contains("output zeroed"),
        "{name}: {f}"
    );
    assert!(
        out.contains(&format!("stop: {}", name_of(sig))),
        "{name}: {out}"
    );
    let st = hw_state(&dir);
    assert_eq!(
        (st["closed"].as_str(), st["output_v"].as_str()),
        ("1", "0"),
        "{name}"
    );
}

fn name_of(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        libc::SIGQUIT => "SIGQUIT",
        _ => "?",
    }
}

#[test]
fn sigint_stops_with_130_and_zero_output() {
    signal_stop(libc::SIGINT, 130, "sigint");
}

#[test]
fn sigterm_stops_with_143_and_zero_output() {
    signal_stop(libc::SIGTERM, 143, "sigterm");
}

#[test]
fn sighup_stops_with_129_and_zero_output() {
    // the SSH connection or the terminal drops
    signal_stop(libc::SIGHUP, 129, "sighup");
}

#[test]
fn sigquit_stops_with_131_and_zero_output() {
    signal_stop(libc::SIGQUIT, 131, "sigquit");
}

#[test]
fn tracking_at_1khz_with_quantization_within_the_core_bound() {
    let dir = tmp("rms");
    let o = output_unstalled(|| hil_run_rt(&dir, &["--duration", "2", "--max-overruns", "100000"]));
    let (code, out, err) = text(&o);
    assert_eq!(code, 0, "{out}\n{err}");
    let (names, rows) = csv(&dir.join("log.csv"));
    let (p, skipped) = periods_and_skipped(&out);
    assert_eq!((p + skipped, p as usize), (2000, rows.len()));
    let iy = names.iter().position(|n| n == "y").unwrap();
    let iym = names.iter().position(|n| n == "y_m").unwrap();
    let step = std::f64::consts::TAU / 4096.0;
    let mut sum = 0.0;
    for r in &rows {
        // the mock's encoder quantizes: y is a whole number of counts
        assert!(((r[iy] / step) - (r[iy] / step).round()).abs() < 1e-6);
        sum += (r[iy] - r[iym]).powi(2);
    }
    let rms = (sum / rows.len() as f64).sqrt();
    eprintln!("HIL mock, 2 s at 1 kHz, 4096 counts: RMS(y - y_m) = {rms:.3e} rad");
    assert!(rms <= 1.5e-3, "RMS {rms:.3e} rad > 1.5e-3\n{out}");
    let calls = record(&dir);
    assert_start_and_stop(&calls, "rms");
    assert_eq!(assert_periods(&calls, "rms", true), rows.len());
}

#[test]
fn deflection_link_encoder_adds_the_motor_angle() {
    let dir = tmp("deflection");
    let o = output_unstalled(|| {
        let mut c = hil_run_rt(
            &dir,
            &[
                "--duration",
                "2",
                "--max-overruns",
                "100000",
                "--link-encoder",
                "deflection",
                "--motor-encoder-channel",
                "1",
            ],
        );
        c.env("MOCK_HIL_LINK_MODE", "deflection");
        c
    });
    let (code, out, err) = text(&o);
    assert_eq!(code, 0, "{out}\n{err}");
    let (names, rows) = csv(&dir.join("log.csv"));
    let (p, skipped) = periods_and_skipped(&out);
    assert_eq!((p + skipped, p as usize), (2000, rows.len()));
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (iy, iym, iqm) = (col("y"), col("y_m"), col("q_m"));
    let step = std::f64::consts::TAU / 4096.0;
    let whole = |x: f64| ((x / step) - (x / step).round()).abs() < 1e-6;
    let mut sum = 0.0;
    let mut deflected = 0;
    for r in &rows {
        // y = motor reading + deflection reading, both whole numbers of counts
        assert!(whole(r[iqm]) && whole(r[iy] - r[iqm]), "{r:?}");
        if (r[iy] - r[iqm]).abs() > 0.5 * step {
            deflected += 1;
        }
        sum += (r[iy] - r[iym]).powi(2);
    }
    // the spring does deflect, so the sum is not just the motor angle
    assert!(
        deflected > 100,
        "only {deflected} samples with a deflection"
    );
    let rms = (sum / rows.len() as f64).sqrt();
    eprintln!("HIL mock, deflection encoder + motor encoder: RMS(y - y_m) = {rms:.3e} rad");
    assert!(rms <= 1.5e-3, "RMS {rms:.3e} rad > 1.5e-3\n{out}");
    let calls = record(&dir);
    assert_start_and_stop(&calls, "deflection");
    let read = calls.iter().find(|c| c.name == "hil_read_encoder").unwrap();
    assert_eq!(arg(read, "ch"), Some("0,1"), "{read:?}");
}

#[test]
fn deflection_link_encoder_without_a_motor_encoder_is_a_configuration_error() {
    let dir = tmp("deflection-nomotor");
    let (code, _, err) = text(&output(hil_run(
        &dir,
        &["--duration", "0.1", "--link-encoder", "deflection"],
    )));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--link-encoder deflection needs --motor-encoder-channel"),
        "{err}"
    );
    assert_card_untouched(&dir);
}

#[test]
fn hil_without_an_amplifier_scale_is_a_configuration_error() {
    let dir = tmp("novpa");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--backend", "hil", "--hil-lib"])
        .arg(mock_hil())
        .arg("--log")
        .arg(dir.join("log.csv"))
        .args(["--duration", "0.1", "--quiet", "--no-rt"])
        .env("MOCK_HIL_RECORD", dir.join("record.txt"));
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--volts-per-amp is required with --backend hil"),
        "{err}"
    );
    assert_card_untouched(&dir);
}

#[test]
fn missing_hil_library_is_a_configuration_error() {
    let dir = tmp("nolib");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--backend", "hil", "--volts-per-amp", "1.0", "--hil-lib"])
        .arg(dir.join("libnothere.so"))
        .arg("--log")
        .arg(dir.join("log.csv"))
        .args(["--duration", "0.1"]);
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot load the HIL library"), "{err}");
}

#[test]
fn a_stop_signal_ends_a_loop_whose_reads_keep_stalling() {
    // from the 100th read on every read takes 3 ms: each is dropped and read again, and
    // with --max-overruns / --max-skip out of the way (and a watchdog that does not
    // expire first) only the signal can end the run before its 20 s
    let dir = tmp("slow-reads-signal");
    let mut c = hil_run(
        &dir,
        &[
            "--duration",
            "20",
            "--max-overruns",
            "100000000",
            "--watchdog-timeout",
            "30",
        ],
    );
    c.env("MOCK_HIL_DELAY", "hil_read_encoder@100:3000")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = c.spawn().unwrap();
    let t0 = Instant::now();
    while record(&dir)
        .iter()
        .filter(|c| c.name == "hil_read_encoder")
        .count()
        < 200
    {
        assert!(t0.elapsed() < Duration::from_secs(60), "loop never ran");
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Instant::now();
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let waited = sent.elapsed();
    let (code, out, err) = text(&o);
    assert_eq!(code, 130, "exit code\n{out}\n{err}");
    assert!(out.contains("stop: SIGINT"), "{out}");
    // within a read or two of the signal, not at the end of the duration (the stop
    // sequence and the process exit included)
    assert!(
        waited < Duration::from_secs(5),
        "stopped {waited:?} after SIGINT"
    );
    let st = hw_state(&dir);
    assert_eq!((st["closed"].as_str(), st["output_v"].as_str()), ("1", "0"));
}
