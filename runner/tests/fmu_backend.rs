//! `--backend fmu`: the plant FMU as the joint (software in the loop), against the
//! emulated joint it must reproduce, and its refusals and safety stops with a test FMU
//! that misbehaves on request (runner/test-plant); each for the FMI 2.0 and the FMI 3.0
//! FMUs (the FMI 3.0 plant gives the FMI 2.0 plant's log, bit for bit).

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use common::*;

/// FlexibleJoint.fmu, built once per test binary with
/// `cargo run --release -p fmu-build -- --only plant --out <tmp>`.
fn plant_fmu() -> PathBuf {
    static FMU: OnceLock<PathBuf> = OnceLock::new();
    FMU.get_or_init(|| {
        let dir =
            std::env::temp_dir().join(format!("flexjoint-run-plant-build-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .args([
                "run",
                "--release",
                "-p",
                "fmu-build",
                "--",
                "--only",
                "plant",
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
        let fmu = dir.join("FlexibleJoint.fmu");
        assert!(fmu.is_file(), "{} missing", fmu.display());
        fmu
    })
    .clone()
}

/// The FMI 3.0 FlexibleJoint.fmu of the same build (`<out>/fmi3/`).
fn plant_fmu3() -> PathBuf {
    let fmu = plant_fmu().parent().unwrap().join("fmi3/FlexibleJoint.fmu");
    assert!(fmu.is_file(), "{} missing", fmu.display());
    fmu
}

/// The FMI 3.0 UdeSmcController.fmu of the controller's build (`<out>/fmi3/`).
fn controller_fmu3() -> PathBuf {
    let fmu = controller_fmu()
        .parent()
        .unwrap()
        .join("fmi3/UdeSmcController.fmu");
    assert!(fmu.is_file(), "{} missing", fmu.display());
    fmu
}

/// The misbehaving plant's modelDescription.xml (runner/test-plant/src/lib.rs), with
/// `interface` as its interface element.
fn misbehaving_xml(interface: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MisbehavingPlant" guid="{{6d697362-6568-6176-696e-67706c616e74}}" numberOfEventIndicators="0">
  {interface}
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="fail_at_step" valueReference="0" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="nan_at_step" valueReference="1" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"#
    )
}

/// The misbehaving plant's FMI 3.0 modelDescription.xml (the table fmi_layer derives
/// from the FMI 2.0 one: `time` first, value references unique across types), with
/// `interface` as its interface element.
fn misbehaving_xml3(interface: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="MisbehavingPlant" instantiationToken="{}">
  {interface}
  <LogCategories>
    <Category name="logStatusWarning"/>
    <Category name="logStatusError"/>
    <Category name="logStatusFatal"/>
  </LogCategories>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous"/>
    <Int32 name="fail_at_step" valueReference="3" causality="parameter" variability="fixed" start="0"/>
    <Int32 name="nan_at_step" valueReference="4" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"#,
        misbehaving_plant::instantiation_token3()
    )
}

/// The misbehaving plant's shared library of FMI version `v` (2 or 3; `cargo build -p
/// misbehaving-plant-fmi2 -p misbehaving-plant-fmi3`, one cdylib per version).
fn misbehaving_lib(v: u8) -> Vec<u8> {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .args([
                "build",
                "-p",
                "misbehaving-plant-fmi2",
                "-p",
                "misbehaving-plant-fmi3",
            ])
            .current_dir(workspace())
            .output()
            .expect("cargo build -p misbehaving-plant-fmi2 -p misbehaving-plant-fmi3");
        assert!(
            out.status.success(),
            "building the misbehaving plant failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
    let lib = target_dir()
        .join("debug")
        .join(format!("libmisbehaving_plant_fmi{v}.so"));
    assert!(lib.is_file(), "{} missing", lib.display());
    std::fs::read(lib).unwrap()
}

/// Pack the misbehaving plant into `dir/name.fmu`.
fn misbehaving_fmu(dir: &Path, name: &str, interface: &str) -> PathBuf {
    pack(
        dir,
        name,
        &misbehaving_xml(interface),
        "binaries/linux64/misbehaving_plant.so",
        &misbehaving_lib(2),
    )
}

/// Pack the FMI 3.0 misbehaving plant into `dir/name.fmu`.
fn misbehaving_fmu3(dir: &Path, name: &str, interface: &str) -> PathBuf {
    pack(
        dir,
        name,
        &misbehaving_xml3(interface),
        "binaries/x86_64-linux/misbehaving_plant.so",
        &misbehaving_lib(3),
    )
}

fn pack(dir: &Path, name: &str, xml: &str, lib_path: &str, lib: &[u8]) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    let f = std::fs::File::create(&path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(xml.as_bytes()).unwrap();
    z.start_file(lib_path, opts).unwrap();
    z.write_all(lib).unwrap();
    // fmi_layer's fmi3InstantiateCoSimulation wants the resources folder to exist
    z.add_directory("resources/", opts).unwrap();
    z.finish().unwrap();
    path
}

const CS: &str = r#"<CoSimulation modelIdentifier="misbehaving_plant" canHandleVariableCommunicationStepSize="true"/>"#;
const ME: &str = r#"<ModelExchange modelIdentifier="misbehaving_plant"/>"#;
const CS3: &str = r#"<CoSimulation modelIdentifier="misbehaving_plant" canHandleVariableCommunicationStepSize="true" hasEventMode="false" mightReturnEarlyFromDoStep="false"/>"#;
const ME3: &str = r#"<ModelExchange modelIdentifier="misbehaving_plant"/>"#;
const SE3: &str = r#"<ScheduledExecution modelIdentifier="misbehaving_plant"/>"#;

fn fmu_run(dir: &Path, plant: &Path, extra: &[&str]) -> Command {
    fmu_run_with(dir, &controller_fmu(), plant, extra)
}

/// [`fmu_run`] with the controller FMU `controller`.
fn fmu_run_with(dir: &Path, controller: &Path, plant: &Path, extra: &[&str]) -> Command {
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller)
        .args(["--backend", "fmu", "--plant-fmu"])
        .arg(plant)
        .arg("--log")
        .arg(dir.join("log.csv"))
        .arg("--quiet")
        .args(extra);
    c
}

fn column(names: &[String], rows: &[Vec<f64>], name: &str) -> Vec<u64> {
    let i = names.iter().position(|n| n == name).unwrap();
    rows.iter().map(|r| r[i].to_bits()).collect()
}

#[test]
fn plant_fmu_reproduces_the_emulated_joint_bit_for_bit() {
    // The emulated joint is the plant FMU's physics in-process (quantized to 4096
    // counts, 0.94 A limit): driven by the same loop, the plant FMU gives the same log.
    let dir = tmp("sil-vs-emulated");
    let emu = dir.join("emulated");
    std::fs::create_dir_all(&emu).unwrap();
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "5", "--quiet", "--log"])
        .arg(emu.join("log.csv"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let (code, out, err) = text(&output(fmu_run(
        &dir,
        &plant_fmu(),
        &[
            "--fast",
            "--duration",
            "5",
            "--plant-set",
            "encoder_counts=4096",
            "--plant-set",
            "u_max=0.94",
        ],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(err.contains("fmu FlexibleJoint backend"), "{err}");
    assert!(out.contains("stop: completed"), "{out}");
    let (names, rows) = csv(&dir.join("log.csv"));
    let (names_e, rows_e) = csv(&emu.join("log.csv"));
    assert_eq!(rows.len(), 5000);
    assert_eq!(rows_e.len(), 5000);
    for col in ["t", "y", "u", "y_m", "x_hat[1]", "e_hat[1]", "sigma"] {
        assert_eq!(
            column(&names, &rows, col),
            column(&names_e, &rows_e, col),
            "{col}"
        );
    }
    // and it is a real closed loop: the link moved to the reference
    let y = column(&names, &rows, "y");
    assert!(
        f64::from_bits(y[4999]) > 0.45,
        "{}",
        f64::from_bits(y[4999])
    );
}

#[test]
fn plant_fmu_runs_in_real_time_by_default() {
    let dir = tmp("sil-rt");
    // a loaded shared machine stalls the loop: skip those periods rather than trip
    let (code, out, err) = text(&output(fmu_run(
        &dir,
        &plant_fmu(),
        &[
            "--no-rt",
            "--duration",
            "0.3",
            "--max-skip",
            "100000",
            "--max-overruns",
            "100000",
        ],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    // the real-time summary: latencies were measured against deadlines
    assert!(out.contains("wake-up latency"), "{out}");
    let (ran, skipped) = periods_and_skipped(&out);
    assert_eq!(ran + skipped, 300, "{out}");
}

#[test]
fn ports_and_settings_are_checked() {
    let dir = tmp("sil-ports");
    let plant = plant_fmu();
    for (extra, msg) in [
        (&["--plant-output", "q_x"][..], "--plant-output `q_x`: "),
        (&["--plant-input", "y"][..], "--plant-input `y`"),
        (
            &["--plant-input", "nope"][..],
            "its Real Input variables are: u, d",
        ),
        (&["--plant-set", "K_s=abc"][..], "`abc` is not a number"),
        (&["--plant-set", "K_s=-1"][..], "refused"),
        (
            &["--plant-set", "no_such=1"][..],
            "has no variable `no_such`",
        ),
        (&["--plant-set", "y=1"][..], "not a parameter or input"),
        (&["--noise-std", "0.1"][..], "--plant-set"),
    ] {
        let mut all = vec!["--fast", "--duration", "1"];
        all.extend_from_slice(extra);
        let (code, out, err) = text(&output(fmu_run(&dir, &plant, &all)));
        assert_eq!(code, 2, "{extra:?}: {out}\n{err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
        assert!(
            !dir.join("log.csv").exists(),
            "{extra:?}: a log was written"
        );
    }
    // --plant-fmu needs --backend fmu and vice versa
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "1", "--plant-fmu"])
        .arg(&plant);
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2);
    assert!(err.contains("--plant-fmu is for --backend fmu"), "{err}");
    let mut c = runner();
    c.arg("--fmu")
        .arg(controller_fmu())
        .args(["--fast", "--duration", "1", "--backend", "fmu"]);
    let (code, _, err) = text(&output(c));
    assert_eq!(code, 2);
    assert!(err.contains("needs --plant-fmu"), "{err}");
}

#[test]
fn a_plant_fmu_that_is_no_file_is_refused_before_anything_runs() {
    let dir = tmp("sil-nofile");
    for (plant, msg) in [
        (dir.join("missing.fmu"), "does not exist or is not a file"),
        (dir.clone(), "does not exist or is not a file"),
    ] {
        let (code, out, err) = text(&output(fmu_run(
            &dir,
            &plant,
            &["--fast", "--duration", "1"],
        )));
        assert_eq!(code, 2, "{}: {out}\n{err}", plant.display());
        assert!(err.contains(msg), "{}: {err}", plant.display());
        assert!(!dir.join("log.csv").exists(), "a log was written");
    }
    // not a zip archive
    let junk = dir.join("junk.fmu");
    std::fs::write(&junk, b"not a zip").unwrap();
    let (code, _, err) = text(&output(fmu_run(
        &dir,
        &junk,
        &["--fast", "--duration", "1"],
    )));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is not an FMU (zip) archive"), "{err}");
}

#[test]
fn a_model_exchange_only_fmu_is_refused() {
    let dir = tmp("sil-me");
    let fmu = misbehaving_fmu(&dir, "me", ME);
    let (code, out, err) = text(&output(fmu_run(&dir, &fmu, &["--fast", "--duration", "1"])));
    assert_eq!(code, 2, "{out}\n{err}");
    assert!(err.contains("is not a co-simulation FMU"), "{err}");
}

#[test]
fn a_failing_step_is_a_safety_stop_with_the_output_zeroed() {
    let dir = tmp("sil-fail");
    let fmu = misbehaving_fmu(&dir, "fail", CS);
    // control: the same FMU without the failure completes
    let (code, out, err) = text(&output(fmu_run(&dir, &fmu, &["--fast", "--duration", "1"])));
    assert_eq!(code, 0, "{out}\n{err}");
    assert_failing_step_stops(&dir, &fmu, "fmi2DoStep returned fmi2Error");
}

/// The plant FMU `fmu` (the misbehaving one) with `fail_at_step=300`: a safety stop
/// naming `call`, the FMU's own message on stderr (FMI 3.0: through
/// fmi3SetDebugLogging of logStatusError), the output zeroed, and the 301st row (period
/// 300, whose read stepped the plant for the 300th time) the tripping one.
fn assert_failing_step_stops(dir: &Path, fmu: &Path, call: &str) {
    let (code, out, err) = text(&output(fmu_run(
        dir,
        fmu,
        &[
            "--fast",
            "--duration",
            "1",
            "--plant-set",
            "fail_at_step=300",
        ],
    )));
    assert_eq!(code, 3, "{out}\n{err}");
    assert!(out.contains("stop: SAFETY TRIP: I/O error"), "{out}");
    assert!(out.contains(call), "{out}");
    assert!(err.contains("failing as asked"), "{out}\n{err}");
    assert_output_zeroed(dir);
    let (names, rows) = csv(&dir.join("log.csv"));
    assert_eq!(rows.len(), 301, "{out}");
    let stop = names.iter().position(|n| n == "stop").unwrap();
    assert_eq!(rows.last().unwrap()[stop], 1.0);
    assert!(rows[..300].iter().all(|r| r[stop] == 0.0));
}

/// The log's stop record says the output was zeroed.
fn assert_output_zeroed(dir: &Path) {
    let stop = summary(&dir.join("log.csv")).stop;
    assert!(
        stop.output_zeroed && stop.text.contains("output zeroed"),
        "{stop:?}"
    );
}

/// The plant FMU `fmu` with `nan_at_step=200`: a safety stop on the non-finite output,
/// the output zeroed, 201 rows.
fn assert_nan_output_stops(dir: &Path, fmu: &Path) {
    let (code, out, err) = text(&output(fmu_run(
        dir,
        fmu,
        &[
            "--fast",
            "--duration",
            "1",
            "--plant-set",
            "nan_at_step=200",
        ],
    )));
    assert_eq!(code, 3, "{out}\n{err}");
    assert!(out.contains("output is not finite: y = NaN"), "{out}");
    assert_output_zeroed(dir);
    let (_, rows) = csv(&dir.join("log.csv"));
    assert_eq!(rows.len(), 201, "{out}");
}

#[test]
fn a_nan_output_is_a_safety_stop() {
    let dir = tmp("sil-nan");
    let fmu = misbehaving_fmu(&dir, "nan", CS);
    assert_nan_output_stops(&dir, &fmu);
}

// ---- FMI 3.0 plants -------------------------------------------------------------------

/// The columns of a log that are measured wall times, not results.
const TIMING: [&str; 3] = ["late_ns", "read_ns", "work_ns"];

/// A log's rows without its timing columns, as bits, and its stop record's one line.
fn results(path: &Path) -> (Vec<String>, Vec<Vec<u64>>, String) {
    let (names, rows) = csv(path);
    let keep: Vec<usize> = (0..names.len())
        .filter(|&i| !TIMING.contains(&names[i].as_str()))
        .collect();
    let rows = rows
        .iter()
        .map(|r| keep.iter().map(|&i| r[i].to_bits()).collect())
        .collect();
    (
        keep.iter().map(|&i| names[i].clone()).collect(),
        rows,
        stop_text(path),
    )
}

/// Run `--backend fmu` into `dir/<name>/log.csv`; the log's path.
fn sil_log(dir: &Path, name: &str, controller: &Path, plant: &Path, extra: &[&str]) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let (code, out, err) = text(&output(fmu_run_with(&d, controller, plant, extra)));
    assert_eq!(code, 0, "{name}: {out}\n{err}");
    assert!(out.contains("stop: completed"), "{name}: {out}");
    assert!(err.contains("fmu FlexibleJoint backend"), "{name}: {err}");
    d.join("log.csv")
}

#[test]
fn fmi3_plant_gives_the_fmi2_plants_log_bit_for_bit() {
    // every column of every row (the two wall-time columns aside) and the stop line,
    // FMI 3.0 plant with the FMI 2.0 and with the FMI 3.0 controller; and the emulated
    // joint's columns, as plant_fmu_reproduces_the_emulated_joint_bit_for_bit checks
    // them for the FMI 2.0 plant
    let dir = tmp("sil-fmi3-fast");
    let args = [
        "--fast",
        "--duration",
        "5",
        "--plant-set",
        "encoder_counts=4096",
        "--plant-set",
        "u_max=0.94",
    ];
    let (c2, c3) = (controller_fmu(), controller_fmu3());
    let (p2, p3) = (plant_fmu(), plant_fmu3());
    let want = results(&sil_log(&dir, "fmi2", &c2, &p2, &args));
    assert_eq!(want.1.len(), 5000);
    assert!(want.0.len() > 15, "{:?}", want.0);
    for (name, c) in [("fmi3-plant", &c2), ("fmi3-both", &c3)] {
        let got = results(&sil_log(&dir, name, c, &p3, &args));
        assert_eq!(got.0, want.0, "{name}: columns");
        assert_eq!(got.2, want.2, "{name}: the stop");
        for (k, (a, b)) in got.1.iter().zip(&want.1).enumerate() {
            assert_eq!(a, b, "{name}: row {k} differs");
        }
        assert_eq!(got.1.len(), want.1.len(), "{name}: rows");
    }
    let emu = dir.join("emulated");
    std::fs::create_dir_all(&emu).unwrap();
    let mut c = runner();
    c.arg("--fmu")
        .arg(&c2)
        .args(["--fast", "--duration", "5", "--quiet", "--log"])
        .arg(emu.join("log.csv"));
    let (code, out, err) = text(&output(c));
    assert_eq!(code, 0, "{out}\n{err}");
    let (names, rows) = csv(&dir.join("fmi3-plant/log.csv"));
    let (names_e, rows_e) = csv(&emu.join("log.csv"));
    for col in ["t", "y", "u", "y_m", "x_hat[1]", "e_hat[1]", "sigma"] {
        assert_eq!(
            column(&names, &rows, col),
            column(&names_e, &rows_e, col),
            "{col}"
        );
    }
}

#[test]
fn fmi3_array_element_as_the_output() {
    // --plant-output z[1] (the unquantized link angle): an element of the FMI 3.0
    // array z [4], the scalar z[1] of the FMI 2.0 plant
    let dir = tmp("sil-fmi3-element");
    let args = ["--fast", "--duration", "2", "--plant-output", "z[1]"];
    let c2 = controller_fmu();
    let want = results(&sil_log(&dir, "fmi2", &c2, &plant_fmu(), &args));
    let got = results(&sil_log(&dir, "fmi3", &c2, &plant_fmu3(), &args));
    assert_eq!(got, want);
    // and it is not the quantized y of the default output
    let y = results(&sil_log(
        &dir,
        "fmi3-y",
        &c2,
        &plant_fmu3(),
        &[
            "--fast",
            "--duration",
            "2",
            "--plant-set",
            "encoder_counts=4096",
        ],
    ));
    assert_ne!(y.1, got.1);
}

#[test]
fn fmi3_plant_in_real_time_gives_the_fmi2_log() {
    // Real time (the default; --no-rt: no scheduling privileges needed), at 200 Hz. A
    // stall of the machine makes the loop skip periods, which changes the step and from
    // there the trajectory, so the rows are compared up to the first overrun or skipped
    // period of either run: every row both runs computed from the same history is equal. How many
    // rows that is depends on the machine's load alone (a threshold on it failed CI on
    // a loaded machine), so it is reported, not asserted; the --fast test above compares
    // whole logs.
    let dir = tmp("sil-fmi3-rt");
    let args = [
        "--no-rt",
        "--period",
        "0.005",
        "--duration",
        "1",
        "--max-skip",
        "100000",
        "--max-overruns",
        "100000",
        "--plant-set",
        "encoder_counts=4096",
    ];
    let c2 = controller_fmu();
    let a = results(&sil_log(&dir, "fmi2", &c2, &plant_fmu(), &args));
    let b = results(&sil_log(&dir, "fmi3", &c2, &plant_fmu3(), &args));
    assert_eq!(a.0, b.0);
    let col = |name: &str| a.0.iter().position(|n| n == name).unwrap();
    let (skipped, overruns, t) = (col("skipped"), col("overruns"), col("t"));
    // a late period without a skip changes no value, but counts in `overruns`
    let clean = |rows: &[Vec<u64>]| {
        rows.iter()
            .position(|r| f64::from_bits(r[skipped]) != 0.0 || f64::from_bits(r[overruns]) != 0.0)
            .unwrap_or(rows.len())
    };
    let n = clean(&a.1).min(clean(&b.1));
    // the first row is sample 0 of both runs: no stall can come before it
    assert!(n >= 1, "no row before the first skip");
    for k in 0..n {
        assert_eq!(a.1[k], b.1[k], "row {k} differs");
    }
    // each log is the run's whole time line: sample times strictly increasing, from 0
    for rows in [&a.1, &b.1] {
        assert_eq!(f64::from_bits(rows[0][t]), 0.0);
        assert!(
            rows.windows(2)
                .all(|w| f64::from_bits(w[1][t]) > f64::from_bits(w[0][t]))
        );
    }
    if n == a.1.len() && n == b.1.len() {
        // no stall at all: the whole logs, stop line included
        assert_eq!(a.2, b.2);
    }
    eprintln!(
        "{n} of {} rows compared (up to the first overrun)",
        a.1.len()
    );
}

#[test]
fn fmi3_ports_and_settings_are_checked() {
    let dir = tmp("sil-fmi3-ports");
    let plant = plant_fmu3();
    for (extra, msg) in [
        (&["--plant-output", "q_x"][..], "--plant-output `q_x`: "),
        (&["--plant-input", "y"][..], "--plant-input `y`"),
        (
            &["--plant-input", "nope"][..],
            "its Float64 Input variables are: u, d",
        ),
        (
            &["--plant-output", "z"][..],
            "is an FMI 3 array of 4 values; name one element (e.g. `z[1]`)",
        ),
        (&["--plant-input", "z[1]"][..], "not a Float64 Input"),
        (&["--plant-set", "K_s=abc"][..], "`abc` is not a number"),
        (&["--plant-set", "K_s=-1"][..], "refused"),
        (
            &["--plant-set", "encoder_counts=1.5"][..],
            "`1.5` is not an integer",
        ),
        (
            &["--plant-set", "no_such=1"][..],
            "has no variable `no_such`",
        ),
        (&["--plant-set", "y=1"][..], "not a parameter or input"),
        (&["--plant-set", "z=1"][..], "is an FMI 3 array of 4 values"),
    ] {
        let mut all = vec!["--fast", "--duration", "1"];
        all.extend_from_slice(extra);
        let (code, out, err) = text(&output(fmu_run(&dir, &plant, &all)));
        assert_eq!(code, 2, "{extra:?}: {out}\n{err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
        assert!(
            !dir.join("log.csv").exists(),
            "{extra:?}: a log was written"
        );
    }
}

#[test]
fn an_fmi3_model_exchange_or_scheduled_execution_only_fmu_is_refused() {
    let dir = tmp("sil-fmi3-me");
    for (name, interface, what) in [
        ("me3", ME3, "only <ModelExchange>"),
        ("se3", SE3, "only <ScheduledExecution>"),
    ] {
        let fmu = misbehaving_fmu3(&dir, name, interface);
        let (code, out, err) = text(&output(fmu_run(&dir, &fmu, &["--fast", "--duration", "1"])));
        assert_eq!(code, 2, "{name}: {out}\n{err}");
        assert!(err.contains("is not a co-simulation FMU"), "{name}: {err}");
        assert!(err.contains(what), "{name}: {err}");
        assert!(!dir.join("log.csv").exists(), "{name}: a log was written");
    }
}

#[test]
fn fmi3_array_elements_are_not_set() {
    // a description (refused before the binary is asked anything about it) whose input
    // `u` and parameter `nan_at_step` are arrays of 2
    let dir = tmp("sil-fmi3-arrays");
    let xml = misbehaving_xml3(CS3)
        .replace(
            r#"<Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0"/>"#,
            r#"<Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>"#,
        )
        .replace(
            r#"<Int32 name="nan_at_step" valueReference="4" causality="parameter" variability="fixed" start="0"/>"#,
            r#"<Int32 name="nan_at_step" valueReference="4" causality="parameter" variability="fixed" start="0 0"><Dimension start="2"/></Int32>"#,
        );
    assert!(xml.matches("<Dimension").count() == 2, "{xml}");
    let fmu = pack(
        &dir,
        "arrays",
        &xml,
        "binaries/x86_64-linux/misbehaving_plant.so",
        &misbehaving_lib(3),
    );
    for (extra, msg) in [
        (
            &["--plant-input", "u[1]"][..],
            "--plant-input `u[1]`: an element of the FMI 3 array `u` (2 values)",
        ),
        (
            &["--plant-input", "u"][..],
            "is an FMI 3 array of 2 values; name one element (e.g. `u[1]`)",
        ),
    ] {
        let mut all = vec!["--fast", "--duration", "1"];
        all.extend_from_slice(extra);
        let (code, out, err) = text(&output(fmu_run(&dir, &fmu, &all)));
        assert_eq!(code, 2, "{extra:?}: {out}\n{err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
    }
    // with `u` a scalar again: --plant-set of an element of `nan_at_step`, and of the
    // whole array
    let xml1 = xml.replace(
        r#"<Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>"#,
        r#"<Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0"/>"#,
    );
    let fmu1 = pack(
        &dir,
        "array-param",
        &xml1,
        "binaries/x86_64-linux/misbehaving_plant.so",
        &misbehaving_lib(3),
    );
    for (set, msg) in [
        (
            "nan_at_step[2]=1",
            "--plant-set nan_at_step[2]=1: `nan_at_step[2]` is an element of the FMI 3 array `nan_at_step` (2 values); setting one element of an array is not supported",
        ),
        ("nan_at_step=1", "`nan_at_step` of "),
    ] {
        let (code, out, err) = text(&output(fmu_run(
            &dir,
            &fmu1,
            &["--fast", "--duration", "1", "--plant-set", set],
        )));
        assert_eq!(code, 2, "{set}: {out}\n{err}");
        assert!(err.contains(msg), "{set}: {err}");
        assert!(err.contains("FMI 3 array"), "{set}: {err}");
    }
}

#[test]
fn an_fmi3_plant_without_the_ports_is_refused() {
    // the misbehaving plant has `u` and `y`, no `d`
    let dir = tmp("sil-fmi3-noport");
    let fmu = misbehaving_fmu3(&dir, "cs3", CS3);
    let (code, out, err) = text(&output(fmu_run(
        &dir,
        &fmu,
        &["--fast", "--duration", "1", "--plant-input", "d"],
    )));
    assert_eq!(code, 2, "{out}\n{err}");
    assert!(
        err.contains("--plant-input `d`: ") && err.contains("its Float64 Input variables are: u"),
        "{err}"
    );
}

#[test]
fn a_failing_fmi3_step_is_a_safety_stop_with_the_output_zeroed() {
    let dir = tmp("sil-fmi3-fail");
    let fmu = misbehaving_fmu3(&dir, "fail3", CS3);
    // control: the same FMU without the failure completes, with the FMI 2.0 variant's log
    let (code, out, err) = text(&output(fmu_run(&dir, &fmu, &["--fast", "--duration", "1"])));
    assert_eq!(code, 0, "{out}\n{err}");
    let fmi3 = results(&dir.join("log.csv"));
    let fmu2 = misbehaving_fmu(&dir, "fail2", CS);
    let (code, out, err) = text(&output(fmu_run(
        &dir,
        &fmu2,
        &["--fast", "--duration", "1"],
    )));
    assert_eq!(code, 0, "{out}\n{err}");
    assert_eq!(fmi3, results(&dir.join("log.csv")));
    assert_failing_step_stops(&dir, &fmu, "fmi3DoStep returned fmi3Error");
}

#[test]
fn a_nan_output_of_an_fmi3_plant_is_a_safety_stop() {
    let dir = tmp("sil-fmi3-nan");
    let fmu = misbehaving_fmu3(&dir, "nan3", CS3);
    assert_nan_output_stops(&dir, &fmu);
}
