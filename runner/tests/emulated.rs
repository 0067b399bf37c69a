//! The emulated backend, the command line's refusals, and FMU unpacking safety.

mod common;

use std::io::Write;

use common::*;

#[test]
fn fast_emulated_run_tracks_within_the_core_bound() {
    let dir = tmp("fast");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "20", "--quiet", "--log"])
        .arg(dir.join("log.csv"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("RMS model-following error (true link angle)"))
        .unwrap_or_else(|| panic!("{out}"));
    let rms: f64 = line
        .split(':')
        .nth(1)
        .unwrap()
        .trim()
        .trim_end_matches(" rad")
        .parse()
        .unwrap();
    assert!(rms <= 1.5e-3, "{out}");
    let (_, rows) = csv(&dir.join("log.csv"));
    assert_eq!(rows.len(), 20_000);
}

#[test]
fn bad_usage_and_configuration_exit_2() {
    let dir = tmp("usage");
    let fmu = controller_fmu();
    let log = dir.join("log.csv");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--period=-1"], "--period"),
        (vec!["--reference", "ramp:1"], "bad reference"),
        (vec!["--reference", "square:2:10"], "--max-link-angle"),
        (vec!["--set", "nosuch=1"], "no variable `nosuch`"),
        (vec!["--set", "k"], "NAME=VALUE"),
        (vec!["--set", "y=1"], "not a parameter"),
        (vec!["--set", "observer_bandwidth=abc"], "not a number"),
        (vec!["--fast"], "--fast needs --duration"),
        (vec!["--max-overruns", "0"], "--max-overruns"),
        (vec!["--backend", "bogus"], "invalid value"),
        (vec!["--disturbance", "x"], "bad disturbance"),
        (vec!["--no-such-flag"], "unexpected argument"),
        (vec!["--spin-us", "1000"], "below the period"),
        (vec!["--spin-us=-5"], "--spin-us must be >= 0"),
        (vec!["--spin-us", "50", "--no-spin"], "cannot be used with"),
        (
            vec!["--inject-console-event", "close@0.1"],
            "Windows test hook",
        ),
    ];
    for (args, expect) in cases {
        let mut c = runner();
        c.arg("--fmu").arg(&fmu).arg("--log").arg(&log);
        if args != ["--fast"] {
            c.args(["--duration", "0.01"]);
        }
        c.args(&args);
        let (code, out, err) = text(&output(c));
        assert_eq!(code, 2, "{args:?}: {out}\n{err}");
        assert!(err.contains(expect), "{args:?}: `{expect}` not in {err}");
    }
    // an FMU that does not exist, and a file that is not an FMU
    let mut c = runner();
    c.arg("--fmu")
        .arg(dir.join("nothere.fmu"))
        .args(["--duration", "0.01"]);
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("does not exist"), "{err}");
    std::fs::write(dir.join("junk.fmu"), b"not a zip").unwrap();
    let mut c = runner();
    c.arg("--fmu")
        .arg(dir.join("junk.fmu"))
        .args(["--duration", "0.01"]);
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not an FMU"), "{err}");
}

#[test]
fn set_changes_the_design() {
    // filter_order = 1 designs and runs; an unstable design is refused with exit 2
    let dir = tmp("set");
    let run_with = |set: &str| {
        let mut c = runner();
        c.arg("--fmu")
            .arg(controller_fmu())
            .args([
                "--fast",
                "--duration",
                "1",
                "--quiet",
                "--set",
                set,
                "--log",
            ])
            .arg(dir.join("log.csv"));
        text(&output(c))
    };
    let (code, out, err) = run_with("filter_order=1");
    assert_eq!(code, 0, "{out}\n{err}");
    let (code, out, err) = run_with("k=-1");
    assert_eq!(code, 2, "{out}\n{err}");
}

fn zip_with(path: &std::path::Path, entries: &[(&str, &[u8])]) {
    let f = std::fs::File::create(path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, data) in entries {
        z.start_file(*name, opts).unwrap();
        z.write_all(data).unwrap();
    }
    z.finish().unwrap();
}

#[test]
fn malicious_fmu_is_refused_before_extraction() {
    let dir = tmp("evil");
    let evil = dir.join("evil.fmu");
    let md = b"<fmiModelDescription/>".to_vec();
    let marker = format!("flexjoint-run-evil-{}", std::process::id());
    let escape = format!("../../{marker}");
    zip_with(&evil, &[("modelDescription.xml", &md), (&escape, b"pwned")]);
    let err = flexjoint_run::import::check_archive(&evil).unwrap_err();
    assert!(err.contains("escape"), "{err}");
    let mut c = runner();
    c.arg("--fmu")
        .arg(&evil)
        .args(["--duration", "0.01", "--log"])
        .arg(dir.join("log.csv"));
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("would escape the extraction folder"), "{err}");
    // nothing was written two levels above any temporary extraction folder
    let tmp = std::env::temp_dir();
    for base in [
        tmp.clone(),
        tmp.parent().unwrap_or(&tmp).to_path_buf(),
        "/".into(),
    ] {
        assert!(
            !base.join(&marker).exists(),
            "{}",
            base.join(&marker).display()
        );
    }
    // the plain `../../x` of the issue, and an absolute path, are refused too
    for name in ["../../x", "/tmp/x", "a/../../x"] {
        zip_with(&evil, &[("modelDescription.xml", &md), (name, b"x")]);
        assert!(
            flexjoint_run::import::check_archive(&evil).is_err(),
            "{name}"
        );
    }
    // the real FMU passes
    flexjoint_run::import::check_archive(&controller_fmu()).unwrap();
}

#[test]
fn plot_draws_a_png() {
    let dir = tmp("plot");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "2", "--quiet", "--log"])
        .arg(dir.join("log.csv"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let mut c = runner();
    c.arg("plot")
        .arg(dir.join("log.csv"))
        .arg("-o")
        .arg(dir.join("run.png"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let png = std::fs::read(dir.join("run.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let mut c = runner();
    c.arg("plot").arg(dir.join("nothere.csv"));
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2, "{err}");
}

#[test]
fn log_every_n_keeps_every_nth_row_and_0_keeps_none() {
    let dir = tmp("log-every");
    let run = |n: &str, log: &str| {
        let mut c = runner();
        c.arg("--fmu")
            .arg(controller_fmu())
            .args([
                "--fast",
                "--duration",
                "1",
                "--quiet",
                "--log-every",
                n,
                "--log",
            ])
            .arg(dir.join(log));
        let (code, out, err) = text(&output(c));
        assert_eq!(code, 0, "{out}\n{err}");
        out
    };
    let all = run("1", "all.csv");
    let tenth = run("10", "tenth.csv");
    let none = run("0", "none.csv");
    let (names, rows) = csv(&dir.join("all.csv"));
    let (names_10, rows_10) = csv(&dir.join("tenth.csv"));
    let (names_0, rows_0) = csv(&dir.join("none.csv"));
    assert_eq!(names, names_10);
    assert_eq!(names, names_0);
    assert_eq!(rows.len(), 1000);
    assert_eq!(rows_10.len(), 100);
    assert!(rows_0.is_empty());
    // the same periods, the same values (the timing columns aside)
    let t = names.iter().position(|n| n == "t").unwrap();
    let late = names.iter().position(|n| n == "late_ns").unwrap();
    for (j, r) in rows_10.iter().enumerate() {
        assert_eq!(r[t], rows[10 * j][t]);
        assert_eq!(r[..late], rows[10 * j][..late], "row {j}");
    }
    // the summary does not depend on what is logged
    let rms = |out: &str| {
        out.lines()
            .find(|l| l.starts_with("RMS model-following error (y"))
            .unwrap()
            .to_string()
    };
    assert_eq!(rms(&all), rms(&tenth));
    assert_eq!(rms(&all), rms(&none));
    assert!(none.contains("(0 rows)"), "{none}");
    // the summary file is still written, with the stop and every period's statistics
    let s = summary(&dir.join("none.csv"));
    assert_eq!(s.stop.text, "completed; output zeroed (1 write(s))");
    assert_eq!((s.rows, s.summary.unwrap().periods), (Some(0), 1000));
}

/// The log holds the header and numeric rows only; how the run stopped, the summary
/// printed on exit and the columns' units are in `LOG.summary.json` beside it.
#[test]
fn the_log_is_plain_csv_and_its_summary_file_holds_the_stop_and_the_summary() {
    use flexjoint_run::sidecar::{Outcome, StopKind};
    let dir = tmp("summary-file");
    let log = dir.join("run.csv");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "1.5", "--quiet", "--log"])
        .arg(&log);
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        !text.contains('#'),
        "a comment in the log:\n{}",
        text.lines().last().unwrap()
    );
    let s = summary(&log);
    assert_eq!(s.format, "flexjoint-run summary");
    assert_eq!(s.log, "run.csv");
    let sidecar = dir.join("run.summary.json");
    assert!(
        out.contains(&format!("summary: {}", sidecar.display())),
        "{out}"
    );
    assert_eq!(s.stop.kind, StopKind::Completed);
    assert_eq!((s.stop.period, s.stop.t_s), (Some(1500), Some(1.5)));
    assert_eq!(
        (s.stop.outcome, s.stop.zero_writes, s.stop.exit_code),
        (Outcome::Zeroed, 1, 0)
    );
    assert!(s.stop.output_zeroed && !s.stop.danger);
    assert_eq!(
        (s.run.period_s, s.run.duration_s, s.run.fast),
        (1e-3, Some(1.5), true)
    );
    assert_eq!((s.run.backend.as_str(), s.run.fmi_version), ("emulated", 2));
    let sum = s.summary.as_ref().expect("the loop ran");
    assert_eq!((sum.periods, s.rows), (1500, Some(1500)));
    assert!(sum.timing.is_none(), "--fast has no deadlines");
    // the numbers printed on exit
    let printed = |key: &str| -> String {
        let l = out
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("{out}"));
        l[key.len()..].trim().to_string()
    };
    assert_eq!(printed("periods:"), "1500");
    assert_eq!(
        printed("RMS model-following error (y - y_m, measured):"),
        format!("{:.4e} rad", sum.rms_error_rad.unwrap())
    );
    assert_eq!(printed("max |u|:"), format!("{:.4} A", sum.max_abs_u_a));
    // the units of the FMU's modelDescription.xml, the runner's own for the rest
    use flexjoint_run::units::UnitOf::{Declared, None as NoUnit};
    let units = s.units();
    for (n, u) in [
        ("t", Declared("s")),
        ("y", Declared("rad")),
        ("u", Declared("A")),
        ("x_hat[2]", Declared("rad/s")),
        ("e_hat[1]", Declared("A")),
        ("e_hat[2]", Declared("A/s")),
        ("sigma", NoUnit),
        ("work_ns", Declared("ns")),
        ("stop", NoUnit),
    ] {
        assert_eq!(units.of(n), u, "{n}");
    }
}

/// A run killed before its end (SIGKILL: no stop sequence in the process, the watchdog's
/// job on hardware) leaves its log without a summary file, not with the summary an
/// earlier run left under the same name.
#[test]
fn a_killed_run_leaves_no_stale_summary_file() {
    let dir = tmp("killed");
    let log = dir.join("log.csv");
    let sidecar = dir.join("log.summary.json");
    std::fs::write(&sidecar, "{\"from\": \"an earlier run\"}").unwrap();
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args([
            "--duration",
            "60",
            "--quiet",
            "--no-rt",
            "--max-skip",
            "1000000",
            "--log",
        ])
        .arg(&log)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    let mut child = c.spawn().unwrap();
    // the log exists (header written) once the loop is about to start
    let t0 = std::time::Instant::now();
    while (sidecar.exists() || !log.exists()) && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(log.is_file());
    assert!(
        !sidecar.exists(),
        "the earlier run's summary is still there"
    );
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, [std::ffi::OsString::from("log.csv")], "{left:?}");
}

#[test]
fn log_every_still_logs_the_tripping_period() {
    let dir = tmp("log-every-trip");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args([
            "--fast",
            "--duration",
            "1",
            "--quiet",
            "--log-every",
            "0",
            "--inject-fmu-nan-at",
            "123",
            "--log",
        ])
        .arg(dir.join("log.csv"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 3, "{out}\n{err}");
    let (names, rows) = csv(&dir.join("log.csv"));
    assert_eq!(rows.len(), 1, "{out}");
    let t = names.iter().position(|n| n == "t").unwrap();
    let stop = names.iter().position(|n| n == "stop").unwrap();
    assert_eq!(rows[0][stop], 1.0);
    assert!((rows[0][t] - 0.123).abs() < 1e-12, "{:?}", rows[0]);
}

#[test]
fn the_fmi3_controller_gives_the_fmi2_log_bit_for_bit() {
    // fmu-build writes the FMI 3.0 FMUs next to the FMI 2.0 ones, under fmi3/; the
    // runner picks the version from modelDescription.xml's fmiVersion
    let fmu2 = controller_fmu();
    let fmu3 = fmu2
        .parent()
        .unwrap()
        .join("fmi3")
        .join("UdeSmcController.fmu");
    assert!(fmu3.is_file(), "{} missing", fmu3.display());
    let dir = tmp("fmi3");
    let run = |fmu: &std::path::Path, log: &str| {
        let mut c = runner();
        c.arg("--fmu")
            .arg(fmu)
            .args(["--fast", "--duration", "5", "--quiet", "--log"])
            .arg(dir.join(log));
        let (code, out, err) = text(&output(c));
        assert_eq!(code, 0, "{out}\n{err}");
        std::fs::read_to_string(dir.join(log)).unwrap()
    };
    let (a, b) = (run(&fmu2, "fmi2.csv"), run(&fmu3, "fmi3.csv"));
    // the units each FMU declares: FMI 3.0 gives the array e_hat one unit for all its
    // elements (A, A/s, ...), so it declares none
    use flexjoint_run::units::UnitOf;
    let u2 = summary(&dir.join("fmi2.csv")).units();
    let u3 = summary(&dir.join("fmi3.csv")).units();
    assert_eq!(u2.of("e_hat[1]"), UnitOf::Declared("A"));
    assert_eq!(u3.of("e_hat[1]"), UnitOf::None);
    assert_eq!(u3.of("u"), UnitOf::Declared("A"));
    let header: Vec<&str> = a.lines().next().unwrap().split(',').collect();
    assert_eq!(a.lines().next(), b.lines().next(), "the same columns");
    let late = header.iter().position(|n| *n == "late_ns").unwrap();
    let rows = |t: &str| -> Vec<String> {
        t.lines()
            .skip(1)
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split(',').take(late).collect::<Vec<_>>().join(","))
            .collect()
    };
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), 5000);
    assert_eq!(rb.len(), 5000);
    for (k, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!(x, y, "period {k}");
    }
}

#[test]
fn the_summary_reports_the_spin_setting_and_its_cpu_cost() {
    // (what the spin achieves is measured, not asserted: runner/README.md, "Measured on
    // this machine"; here only that each setting is the one in force and reported)
    let dir = tmp("spin");
    let fmu = controller_fmu();
    for (args, expect) in [
        (vec!["--no-spin"], "spin: off (--no-spin)"),
        (
            vec!["--spin-us", "200"],
            "spin: margin 200.0 us (--spin-us)",
        ),
        (vec![], "(learned)"),
    ] {
        let mut c = runner();
        c.arg("--fmu")
            .arg(&fmu)
            .arg("--log")
            .arg(dir.join("log.csv"))
            .args(["--duration", "0.3", "--quiet", "--no-rt"])
            .args(["--max-overruns", "100000", "--max-skip", "100000"])
            .args(&args);
        let (code, out, err) = text(&output(c));
        assert_eq!(code, 0, "{args:?}: {out}\n{err}");
        assert!(out.contains(expect), "{args:?}: `{expect}` not in {out}");
        assert!(out.contains("loop thread CPU: "), "{out}");
        assert!(err.contains("real time: timer: clock_nanosleep"), "{err}");
    }
}
