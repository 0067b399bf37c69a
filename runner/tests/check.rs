//! `flexjoint-run check`, the wiring check, on the mock HIL (the real dlopen backend)
//! and on the emulated joint: the run's start sequence and watchdog, 0 V written every
//! period, the live readout of each encoder (counts, rad) and of `y` as the controller
//! sees it, and the run's stop sequence.

mod common;

use common::*;

const TAU: f64 = std::f64::consts::TAU;

/// A readout line: `(t, link counts, link rad, motor (counts, rad), y)`.
type Line = (f64, i64, f64, Option<(i64, f64)>, f64);

/// Parse a readout line.
fn parse(line: &str) -> Option<Line> {
    let w: Vec<&str> = line.split_whitespace().collect();
    let num = |s: &str| s.parse::<f64>().ok();
    let pos = |tok: &str| w.iter().position(|x| *x == tok);
    let t = num(w.get(2)?)?;
    let i = pos("link")?;
    let lc: i64 = w.get(i + 3)?.parse().ok()?;
    let lr = num(w.get(i + 6)?)?;
    let m = pos("motor")?;
    let motor = if w.get(m + 2) == Some(&"-") {
        None
    } else {
        Some((w.get(m + 3)?.parse().ok()?, num(w.get(m + 6)?)?))
    };
    let y = num(w.get(pos("y")? + 2)?)?;
    Some((t, lc, lr, motor, y))
}

#[test]
fn check_on_the_hil_mock_holds_zero_and_shows_each_encoder() {
    let dir = tmp("check-hil");
    let mut c = runner();
    c.arg("check")
        .args(["--backend", "hil", "--volts-per-amp", "1.0", "--hil-lib"])
        .arg(mock_hil())
        .args([
            "--duration",
            "1.0",
            "--rate",
            "50",
            "--no-rt",
            "--link-encoder",
            "deflection",
            "--motor-encoder-channel",
            "1",
            "--encoder-invert",
        ])
        .env("MOCK_HIL_RECORD", dir.join("record.txt"))
        .env("MOCK_HIL_STATE", dir.join("state.txt"))
        .env("MOCK_HIL_LINK_MODE", "deflection")
        // the link is turned by hand: the deflection encoder reads 0.5 rad more from read 100 on
        .env("MOCK_HIL_LINK_BIAS", "100:0.5");
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let lines: Vec<_> = out.lines().filter_map(parse).collect();
    assert!(lines.len() >= 20, "{out}");
    let step = TAU / 4096.0;
    // Which line is the first after the turn depends on how many periods the loop ran by
    // then, i.e. on the shared machine's load: the lines must show 0 counts, then 325, and
    // never go back.
    let mut turned = 0;
    for &(t, lc, lr, motor, y) in &lines {
        // scale and sign: rad = -counts * 2 pi / 4096 (--encoder-invert)
        assert!(
            (lr + lc as f64 * step).abs() < 1e-5,
            "{t}: {lc} counts, {lr} rad"
        );
        let (mc, mr) = motor.expect("the motor encoder is shown");
        assert!((mr - mc as f64 * step).abs() < 1e-5);
        // y as the controller sees it: motor angle + deflection reading
        assert!((y - (mr + lr)).abs() < 2e-5, "{t}: y {y} vs {mr} + {lr}");
        if turned > 0 || lc != 0 {
            assert_eq!(
                lc, 325,
                "{t}: 0.5 rad = 325.9 counts (floor), read at the link channel"
            );
            turned += 1;
        }
    }
    assert!(turned > 5, "{out}");
    let calls = record(&dir);
    let names: Vec<&str> = calls.iter().map(|c| c.name.as_str()).collect();
    // the run's start sequence, watchdog included
    assert_eq!(
        &names[..10],
        [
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
        ]
    );
    assert_eq!(
        &names[names.len() - 3..],
        ["hil_write_analog", "hil_watchdog_stop", "hil_close"]
    );
    // 0 V throughout, and the watchdog reloaded every period
    let writes: Vec<_> = calls
        .iter()
        .filter(|c| c.name == "hil_write_analog")
        .collect();
    assert!(
        writes
            .iter()
            .all(|c| arg(c, "v") == Some("0") && c.result == 0)
    );
    let reloads = names
        .iter()
        .filter(|n| **n == "hil_watchdog_reload")
        .count();
    let reads = names.iter().filter(|n| **n == "hil_read_encoder").count();
    // every period reads, writes 0 V and reloads the watchdog; the start and the stop write
    // 0 V once more each. How many periods ran (1000 in 1 s, fewer when the shared machine
    // stalls the loop and it skips periods) is the load's, not the check's.
    assert_eq!(writes.len(), reloads + 2, "{} writes", writes.len());
    assert_eq!(reads, reloads);
    assert!((150..=1001).contains(&reloads), "{reloads}");
    let st = hw_state(&dir);
    assert_eq!((st["closed"].as_str(), st["output_v"].as_str()), ("1", "0"));
}

#[test]
fn check_on_the_emulated_joint_and_a_signal() {
    let mut c = runner();
    c.args(["check", "--duration", "0.3", "--no-rt"]);
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let lines: Vec<_> = out.lines().filter_map(parse).collect();
    assert!(lines.len() >= 2, "{out}");
    for (_, lc, lr, motor, y) in lines {
        // at rest with 0 A: the encoder at 0 counts, no motor encoder
        assert_eq!((lc, lr, motor, y), (0, 0.0, None, 0.0));
    }
    assert!(out.contains("stop: completed"), "{out}");
    // a signal stops it like a run
    let mut c = runner();
    c.args(["check", "--no-rt"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = c.spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGHUP) };
    let (code, out, err) = text(&child.wait_with_output().unwrap());
    assert_eq!(code, 129, "{out}\n{err}");
    assert!(out.contains("stop: SIGHUP"), "{out}");
}
