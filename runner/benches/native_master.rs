//! The native master's speed: one 10 s co-simulation at 1 kHz (controller FMU + plant
//! FMU, Case I, the studies' closed loop) through [`flexjoint_run::cosim::Master`], with
//! the controller's initialization restored from the previous run (the master's reuse)
//! and with it run for every spec (`Master::without_init_reuse`), and, measured in the
//! same run as anchors, its parts: the controller FMU's cycle alone (`fmi2SetReal` y and
//! u_m, `fmi2GetReal` u, `fmi2DoStep`: what benches/fmi_cycle.rs times through the C ABI
//! directly), the plant FMU's cycle alone (`fmi2SetReal` u, `fmi2DoStep`, `fmi2GetReal`
//! y), both on an instance initialized once and through the `fmi` crate as the master
//! calls them, and the controller's initialization alone (`fmi2Reset` ..
//! `fmi2ExitInitializationMode`, i.e. the design, and `fmi2Terminate`).
//!
//! A plain harness (no criterion) so that it also runs under valgrind: each figure is
//! the median (and minimum) over `--reps` rounds of wall time and of the thread's CPU
//! time (`CLOCK_THREAD_CPUTIME_ID`, which leaves out waiting for a core on a shared
//! machine); every round times each figure once, in a rotating order. The FMUs are `$UDESMC_FMU_DIR` or `<workspace>/target/fmu` (build them with
//! `cargo run --release -p fmu-build`). Run (from the root of any checkout):
//!
//! ```sh
//! cargo bench -p flexjoint-run --bench native_master -- --reps 30
//! ```
//!
//! Targets (issue 13): one co-simulation <= 3 ms, i.e. <= 300 ns per period.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use flexjoint_run::cosim::{Master, ParamValue, Spec};
use flexjoint_run::import::Fmu;

fn thread_cpu_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer; the clock exists on every Linux since 2.6.12.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(r, 0);
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Median and minimum of wall and CPU nanoseconds of each subject, over `reps` timed
/// calls: in rounds, each subject in turn (in an order that rotates from round to round)
/// runs one untimed warm-up call and then [`BLOCK`] timed calls, so that every timed call
/// follows a call of the same subject (warm caches, as in a batch of specs) while a
/// change of the machine's speed during the run (a shared host) affects every figure
/// alike instead of the first one measured.
fn measure_interleaved(reps: usize, subjects: &mut [Subject<'_>]) -> Vec<[f64; 4]> {
    let k = subjects.len();
    let mut wall = vec![Vec::with_capacity(reps); k];
    let mut cpu = vec![Vec::with_capacity(reps); k];
    let rounds = reps.div_ceil(BLOCK).max(1);
    for round in 0..rounds {
        for j in 0..k {
            let i = (j + round) % k;
            let f = &mut subjects[i].1;
            f(); // warm-up
            for _ in 0..BLOCK.min(reps - round * BLOCK) {
                let (t0, c0) = (Instant::now(), thread_cpu_ns());
                f();
                cpu[i].push((thread_cpu_ns() - c0) as f64);
                wall[i].push(t0.elapsed().as_nanos() as f64);
            }
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[0])
    };
    (0..k)
        .map(|i| {
            let (wm, wn) = med(&mut wall[i]);
            let (cm, cn) = med(&mut cpu[i]);
            [wm, wn, cm, cn]
        })
        .collect()
}

/// A figure: its name and the call timed.
type Subject<'a> = (&'static str, Box<dyn FnMut() + 'a>);

/// Timed calls per subject and round (see [`measure_interleaved`]).
const BLOCK: usize = 4;

fn fmu_dir() -> PathBuf {
    std::env::var_os("UDESMC_FMU_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .parent()
                .unwrap()
                .join("target")
                .join("fmu")
        })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--reps N"))
        .unwrap_or(20usize);
    // `--only cosim|cosim-fresh|controller|design|plant|none`: time that figure alone
    // (or nothing: the start-up alone), for callgrind;
    // `--seconds S`: the co-simulation's length and the anchors' periods (default 10 s).
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .cloned();
    if let Some(o) = &only {
        assert!(
            [
                "cosim",
                "cosim-fresh",
                "controller",
                "design",
                "plant",
                "none"
            ]
            .contains(&o.as_str()),
            "--only cosim|cosim-fresh|controller|design|plant|none, got {o}"
        );
    }
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--seconds S"))
        .unwrap_or(10.0);
    let wanted = |w: &str| only.as_deref().is_none_or(|o| o == w);
    let dir = fmu_dir();
    let controller = dir.join("UdeSmcController.fmu");
    let plant = dir.join("FlexibleJoint.fmu");
    for p in [&controller, &plant] {
        assert!(
            p.is_file(),
            "{} missing: run `cargo run --release -p fmu-build`",
            p.display()
        );
    }
    let n = (seconds * 1000.0).round() as usize;
    let spec = Spec {
        controller: controller.clone(),
        plant: plant.clone(),
        h: 1e-3,
        t_end: seconds,
        controller_parameters: Vec::new(),
        plant_parameters: vec![
            ("u_max".into(), ParamValue::Number(0.94)),
            ("encoder_counts".into(), ParamValue::Int(4096)),
        ],
        case: 1,
        amp: 0.5,
        lost_bound: 0.25,
        traces: Vec::new(),
    };
    let mut master = Master::new();
    let mut fresh_master = Master::without_init_reuse();
    let rms = std::cell::Cell::new(0.0);

    // anchors: each FMU's own cycle through the same wrapper, on one instance
    // initialized once (so the cycle alone: no instantiation, no design), n cycles per
    // round, the time running on
    let c_fmu = Fmu::open(&controller).unwrap();
    let c_vr = |n: &str| c_fmu.var(n).unwrap().vr;
    let (c_y, c_um, c_u) = (c_vr("y"), c_vr("u_m"), c_vr("u"));
    let mut c_inst = c_fmu.instantiate("c").unwrap();
    c_inst.setup_experiment(0.0, None).unwrap();
    c_inst.enter_initialization_mode().unwrap();
    c_inst.exit_initialization_mode().unwrap();
    let mut c_k = 0usize;
    let mut c_last = 0.0;
    let p_fmu = Fmu::open(&plant).unwrap();
    let p_vr = |n: &str| p_fmu.var(n).unwrap().vr;
    let (p_u, p_y) = (p_vr("u"), p_vr("y"));
    let mut p_inst = p_fmu.instantiate("p").unwrap();
    p_inst.setup_experiment(0.0, None).unwrap();
    p_inst.enter_initialization_mode().unwrap();
    p_inst.exit_initialization_mode().unwrap();
    let mut p_k = 0usize;
    // the controller's initialization alone (what a spec without reuse pays once)
    let mut d_inst = c_fmu.instantiate("d").unwrap();

    let mut subjects: Vec<Subject> = Vec::new();
    if wanted("cosim") {
        subjects.push((
            "cosim",
            Box::new(|| {
                let o = master.run(black_box(&spec));
                rms.set(o.summary.expect("the co-simulation ran").rms_err);
            }),
        ));
    }
    if wanted("cosim-fresh") {
        subjects.push((
            "cosim-fresh",
            Box::new(|| {
                let o = fresh_master.run(black_box(&spec));
                let r = o.summary.expect("the co-simulation ran").rms_err;
                // the same closed loop as with the restored initialization
                assert!(rms.get() == 0.0 || r == rms.get(), "{r} vs {}", rms.get());
                rms.set(r);
            }),
        ));
    }
    if wanted("controller") {
        subjects.push((
            "controller",
            Box::new(|| {
                let mut u = c_last;
                for _ in 0..n {
                    let k = c_k;
                    let t = (k as i64 * 1_000_000) as f64 / 1e9;
                    c_inst.set_real(c_y, black_box(0.01 * u)).unwrap();
                    c_inst
                        .set_real(c_um, if k % 10_000 < 5000 { 0.5 } else { -0.5 })
                        .unwrap();
                    u = c_inst.get_real(c_u).unwrap();
                    c_inst.do_step(t, 1e-3).unwrap();
                    c_k += 1;
                }
                c_last = black_box(u);
            }),
        ));
    }
    if wanted("design") {
        subjects.push((
            "design",
            Box::new(|| {
                d_inst.reset().unwrap();
                d_inst.setup_experiment(0.0, Some(seconds)).unwrap();
                d_inst.enter_initialization_mode().unwrap();
                d_inst.exit_initialization_mode().unwrap();
                d_inst.terminate().unwrap();
            }),
        ));
    }
    if wanted("plant") {
        subjects.push((
            "plant",
            Box::new(|| {
                let mut y = 0.0;
                for _ in 0..n {
                    let k = p_k;
                    let t = (k as i64 * 1_000_000) as f64 / 1e9;
                    p_inst
                        .set_real(p_u, if k % 2000 < 1000 { 0.2 } else { -0.2 })
                        .unwrap();
                    p_inst.do_step(t, 1e-3).unwrap();
                    y = p_inst.get_real(p_y).unwrap();
                    p_k += 1;
                }
                black_box(y);
            }),
        ));
    }
    let names: Vec<&str> = subjects.iter().map(|(n, _)| *n).collect();
    let results = measure_interleaved(reps, &mut subjects);
    drop(subjects);
    let get = |w: &str| {
        names
            .iter()
            .position(|n| *n == w)
            .map_or([f64::NAN; 4], |i| results[i])
    };
    let row = |name: &str, m: [f64; 4]| {
        println!(
            "{name:<50} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>7.0} {:>7.0}",
            m[0] / 1e6,
            m[1] / 1e6,
            m[2] / 1e6,
            m[3] / 1e6,
            m[0] / n as f64,
            m[2] / n as f64
        );
    };
    println!(
        "native master, {reps} timed calls per figure, interleaved (ms per {n} periods; ns per period); rms_err {:e}",
        rms.get()
    );
    println!(
        "{:<50} {:>9} {:>9} {:>9} {:>9} {:>7} {:>7}",
        "", "wall med", "wall min", "cpu med", "cpu min", "ns wall", "ns cpu"
    );
    row(
        &format!("co-simulation {seconds} s, Case I (controller init restored)"),
        get("cosim"),
    );
    row(
        &format!("co-simulation {seconds} s, Case I (controller initialized)"),
        get("cosim-fresh"),
    );
    row("anchor: controller FMU cycle alone", get("controller"));
    row("anchor: plant FMU cycle alone", get("plant"));
    row(
        "controller initialization (reset .. exit init)",
        get("design"),
    );
}
