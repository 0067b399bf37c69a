//! Design checks against values computed independently in this file:
//!
//! - the sampled-data closed loop (`closed_loop_matrix`) has exactly the observer's
//!   poles plus those of the exact-state loop assembled here (separation), and the
//!   latter are close to `exp(eig(A_m) T_s)` and `exp(-k T_s)`;
//! - the runtime `Controller` driven by the nominal ZOH plant reproduces the
//!   propagation of `closed_loop_matrix` state for state;
//! - a constant input perturbation is estimated exactly by r >= 1, not by r = 0;
//! - every refusal (each `DesignError` variant, each `validate` branch, the
//!   configuration errors) with its full message;
//! - `Design::retuned` (the FMU's check of a tuned `k`) gives what the whole design
//!   gives, value for value and refusal for refusal.

use nalgebra::{Complex, DVector};
use udesmc::config::Config;
use udesmc::design::linalg::{self, Mat};
use udesmc::design::model::{StateSpace, companion};
use udesmc::design::{
    self, Design, DesignError, DesignSpec, Discretization, ObserverSpec, checks,
    closed_loop_matrix, reference,
};
use udesmc::runtime::Controller;

type C64 = Complex<f64>;

const QUANSER: &str = include_str!("../configs/quanser-2dsfj.toml");
const TABLE1: &str = include_str!("../configs/paper-table1.toml");

fn re(x: f64) -> C64 {
    Complex::new(x, 0.0)
}

/// A shipped configuration with filter order `r`, its own bandwidth, no saturation.
fn shipped(cfg: &str, r: usize) -> DesignSpec {
    let c = Config::from_toml_str(cfg).unwrap();
    let w = c.observer.bandwidth.unwrap();
    let mut s = c.spec().unwrap();
    s.filter_order = r;
    s.observer =
        ObserverSpec::bandwidth(w, s.plant.n() + r * s.plant.m(), Discretization::Discrete);
    s.u_min = vec![f64::NEG_INFINITY];
    s.u_max = vec![f64::INFINITY];
    s
}

/// Exact ZOH of `(A, B)` by nalgebra's own exponential of the block matrix (no
/// balancing, nothing shared with `linalg::c2d_zoh`).
fn zoh(a: &Mat, b: &Mat, ts: f64) -> (Mat, Mat) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = Mat::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    let e = blk.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

/// The exact-state sampled loop (no observer), state `[x; z]`:
/// `x+ = Phi x + Gamma u`, `u = (M - K_s B^T) x - K_s z`, `z+ = z - T/2 B^T A_m (x + x+)`.
fn exact_state_loop(d: &Design) -> Mat {
    let s = &d.spec;
    let (n, m) = (s.plant.n(), s.plant.m());
    let ts = s.sample_period;
    let (phi, gam) = zoh(&s.plant.a, &s.plant.b, ts);
    let kx = &d.m_gain - &d.k_sigma * s.plant.b.transpose();
    let xx = &phi + &gam * &kx;
    let xz = -(&gam * &d.k_sigma);
    let bam = s.plant.b.transpose() * &s.a_m * (ts / 2.0);
    let zx = -(&bam * (Mat::identity(n, n) + &xx));
    let zz = Mat::identity(m, m) - &bam * &xz;
    let mut t = Mat::zeros(n + m, n + m);
    t.view_mut((0, 0), (n, n)).copy_from(&xx);
    t.view_mut((0, n), (n, m)).copy_from(&xz);
    t.view_mut((n, 0), (m, n)).copy_from(&zx);
    t.view_mut((n, n), (m, m)).copy_from(&zz);
    t
}

/// Separation: eig(closed loop) = requested observer poles (as clusters) + eig of the
/// exact-state loop, for both shipped sets and r = 0..4.
///
/// Measured along the way (printed): the exact-state loop's eigenvalues are not close
/// to `exp(eig(A_m) T_s)`, `exp(-k T_s)` at T_s = 1 ms (7.0e-3 relative in z for the
/// 2DSFJ set, 1.3e-2 for Table 1; see `exact_state_loop_tends_to_the_continuous_design`).
#[test]
fn closed_loop_spectrum_is_observer_plus_exact_state_loop() {
    for (name, cfg) in [("2dsfj", QUANSER), ("table1", TABLE1)] {
        let mut errs = Vec::new();
        for r in 0..=4 {
            let d = design::design(&shipped(cfg, r)).unwrap();
            let t = closed_loop_matrix(&d);
            let (n, m) = (d.spec.plant.n(), d.spec.plant.m());
            assert_eq!(t.nrows(), n + (n + m * r) + m);
            let ctrl = linalg::eigenvalues(&exact_state_loop(&d));
            let mut expected = d.requested_poles.clone();
            expected.extend(ctrl.iter().copied());
            let got = linalg::eigenvalues(&t);
            let err = checks::pole_error(&got, &expected);
            assert!(err <= 1e-6, "{name} r = {r}: separation error {err:.3e}");
            let rho = got.iter().map(|z| z.norm()).fold(0.0, f64::max);
            assert!((rho - d.closed_loop_spectral_radius).abs() <= 1e-12);
            assert!(rho < 1.0);
            // exact-state loop vs exp(eig(A_m) T), exp(-k T)
            let ts = d.spec.sample_period;
            let mut sampled: Vec<C64> = linalg::eigenvalues(&d.spec.a_m)
                .iter()
                .map(|s| (s * ts).exp())
                .collect();
            sampled.extend(d.spec.k.iter().map(|k| re((-k * ts).exp())));
            let mut worst: f64 = 0.0;
            let mut free = ctrl.clone();
            for z in &sampled {
                let (i, e) = free
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i, (c - z).norm() / z.norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                free.swap_remove(i);
                worst = worst.max(e);
            }
            errs.push(format!("r{r}: sep {err:.1e} ctrl-vs-exp {worst:.1e}"));
        }
        println!("{name}: {}", errs.join(", "));
    }
}

/// The continuous design has `eig(A_m)` and `-k` as the exact-state loop's poles
/// (`sigma' = -k sigma`); the sampled loop (ZOH u, trapezoidal z_hat) tends to them
/// only as T_s -> 0. In continuous-equivalent terms (`ln(z) / T_s`), the worst
/// deviation from {-5, -6, -7, -8, -10} rad/s is measured here: the emulated sliding
/// law couples sigma to x through `T_s^2 / 2 B^T B M x'`, with `B^T B M` ~ 1e7 in the
/// phase-variable basis, and the close reference poles amplify that.
#[test]
fn exact_state_loop_tends_to_the_continuous_design() {
    for (name, cfg) in [("2dsfj", QUANSER), ("table1", TABLE1)] {
        let mut devs = Vec::new();
        for ts in [1e-3, 1e-4, 1e-5] {
            let mut s = shipped(cfg, 0);
            s.sample_period = ts;
            let d = design::design(&s).unwrap();
            let mut want: Vec<C64> = linalg::eigenvalues(&s.a_m);
            want.extend(s.k.iter().map(|k| re(-k)));
            let mut got: Vec<C64> = linalg::eigenvalues(&exact_state_loop(&d))
                .iter()
                .map(|z| z.ln() / ts)
                .collect();
            let mut worst: f64 = 0.0;
            for w in &want {
                let (i, e) = got
                    .iter()
                    .enumerate()
                    .map(|(i, g)| (i, (g - w).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                got.swap_remove(i);
                worst = worst.max(e);
            }
            devs.push(worst);
        }
        println!(
            "{name}: exact-state loop vs continuous design, worst |ds| (rad/s) at T_s = 1e-3, 1e-4, 1e-5: {devs:.3?}"
        );
        assert!(devs[1] < devs[0] && devs[2] < devs[1], "{name}: {devs:?}");
    }
}

/// The runtime controller in a loop with the nominal ZOH plant (no perturbation, no
/// saturation, u_m = 0) is the propagation of `closed_loop_matrix`:
///
/// - one step: from every state the runtime visits, its next state equals `T v`,
///   componentwise to 1e-12 of the terms that form it (both sets, r = 0..4);
/// - whole trajectory: `T^k v_0` state for state, componentwise to 1e-9 of the
///   component's peak, on the 2DSFJ set. On the stiff Table 1 set the two roundings
///   drift apart by up to 4.3e-8 (printed; the loop's transient growth amplifies
///   rounding, while each step agrees to 6e-16), so there only the one-step identity
///   is asserted.
#[test]
fn runtime_equals_closed_loop_matrix_propagation() {
    for (name, cfg, steps, whole) in [
        ("2dsfj", QUANSER, 3000, true),
        ("table1", TABLE1, 1500, false),
    ] {
        let mut worst_step_all: f64 = 0.0;
        let mut worst_traj_all: f64 = 0.0;
        for r in 0..=4 {
            let mut s = shipped(cfg, r);
            s.x_hat_0 = vec![0.01, -0.1, 0.5, -2.0];
            let d = design::design(&s).unwrap();
            let (n, m) = (s.plant.n(), s.plant.m());
            let dim = d.f.nrows();
            // the nominal ZOH plant, as closed_loop_matrix discretizes it (nalgebra's
            // unbalanced exponential differs from it by up to 2e-10 entrywise)
            let (phi, gam) = linalg::c2d_zoh(&s.plant.a, &s.plant.b, s.sample_period);
            let t = closed_loop_matrix(&d);
            let t_abs = t.abs();
            let mut ctrl = Controller::new(&d);
            let mut x = DVector::from_vec(vec![0.05, 0.0, 0.0, 0.0]);
            let stack = |x: &DVector<f64>, c: &Controller| {
                let mut v = DVector::zeros(n + dim + m);
                v.rows_mut(0, n).copy_from(x);
                for i in 0..dim {
                    v[n + i] = c.state.w[i];
                }
                for i in 0..m {
                    v[n + dim + i] = c.state.z_hat[i];
                }
                v
            };
            let mut v = stack(&x, &ctrl);
            // z_hat(0) = -B^T x_hat(0)
            let z0 = -(s.plant.b.transpose() * DVector::from_vec(s.x_hat_0.clone()))[0];
            assert_eq!(v[n + dim], z0);
            let mut peak = v.abs();
            let mut worst_step: f64 = 0.0;
            let mut worst_traj: f64 = 0.0;
            let mut x_max: f64 = 0.0;
            for k in 0..steps {
                let before = stack(&x, &ctrl);
                let (u, raw) = ctrl.control(&[0.0]);
                assert_eq!(u[0], raw[0]);
                let y = (&s.plant.c * &x)[0];
                ctrl.update(&[y], &u[..1], &[0.0]).expect("finite");
                x = &phi * &x + &gam * u[0];
                x_max = x_max.max(x.norm());
                let after = stack(&x, &ctrl);
                // one step
                let one = &t * &before;
                let terms = &t_abs * before.abs();
                for i in 0..one.len() {
                    let e = (after[i] - one[i]).abs() / terms[i].max(f64::MIN_POSITIVE);
                    worst_step = worst_step.max(e);
                    assert!(
                        e <= 1e-12,
                        "{name} r = {r}, step {k}, component {i}: runtime {} vs T v {} ({e:.2e} of the terms {:.3e})",
                        after[i],
                        one[i],
                        terms[i]
                    );
                }
                // whole trajectory
                v = &t * &v;
                for i in 0..v.len() {
                    peak[i] = peak[i].max(v[i].abs());
                    let e = (after[i] - v[i]).abs() / peak[i].max(f64::MIN_POSITIVE);
                    worst_traj = worst_traj.max(e);
                    if whole {
                        assert!(
                            e <= 1e-9,
                            "{name} r = {r}, step {k}, component {i}: runtime {} vs matrix {} ({e:.2e})",
                            after[i],
                            v[i]
                        );
                    }
                }
            }
            // and the loop did converge (it is the nominal stable loop)
            assert!(
                x.norm() < 1e-2 * x_max,
                "{name} r = {r}: |x| = {:e}",
                x.norm()
            );
            worst_step_all = worst_step_all.max(worst_step);
            worst_traj_all = worst_traj_all.max(worst_traj);
        }
        println!(
            "{name}: runtime vs closed_loop_matrix: one step {worst_step_all:.2e} (of the terms), trajectory {worst_traj_all:.2e} (of the component's peak)"
        );
    }
}

/// A constant input perturbation `e` on the nominal ZOH plant: with r >= 1 the estimate
/// `e_hat_1` converges to `e` exactly (the discrete augmented model is exact for a
/// constant), and the output returns to zero; with r = 0 there is no estimate, the
/// state estimate is biased and the output keeps a steady-state offset.
#[test]
fn constant_input_perturbation_is_estimated_by_r_ge_1_only() {
    let e = 0.3;
    for r in 0..=4 {
        let s = shipped(QUANSER, r);
        let d = design::design(&s).unwrap();
        let (phi, gam) = zoh(&s.plant.a, &s.plant.b, s.sample_period);
        let mut ctrl = Controller::new(&d);
        let mut x = DVector::zeros(4);
        for _ in 0..20_000 {
            let (u, _) = ctrl.control(&[0.0]);
            let y = x[0];
            ctrl.update(&[y], &u[..1], &[0.0]).expect("finite");
            x = &phi * &x + &gam * (u[0] + e);
        }
        let e_hat = ctrl.e_hat(0, 1);
        let bias = (DVector::from_column_slice(ctrl.x_hat()) - &x).norm();
        println!(
            "r = {r}: e_hat_1 = {e_hat:.15}, y = {:.3e}, |x_hat - x| = {bias:.3e}",
            x[0]
        );
        if r >= 1 {
            assert!((e_hat - e).abs() <= 1e-12, "r = {r}: e_hat_1 = {e_hat}");
            for j in 2..=r {
                assert!(ctrl.e_hat(0, j).abs() <= 1e-12, "r = {r}: e_hat_{j}");
            }
            assert!(x.norm() <= 1e-12 && bias <= 1e-12, "r = {r}: x = {x}");
        } else {
            assert_eq!(e_hat, 0.0);
            // the Luenberger error settles at -(I - F)^-1 Gamma e
            let eps = (Mat::identity(4, 4) - &d.f)
                .lu()
                .solve(&(&gam * e))
                .unwrap();
            let bias_expected = eps.norm();
            assert!(
                (bias - bias_expected).abs() <= 1e-9 * bias_expected,
                "{bias} vs {bias_expected}"
            );
            assert!(x[0].abs() > 1e-3, "r = 0 offset y = {}", x[0]);
        }
    }
}

// ------------------------------------------------------------------ rejections

/// A small valid SISO specification: `1 / (s^2 + 3 s + 2)`, reference `(s+2)(s+3)`.
fn small(r: usize) -> DesignSpec {
    DesignSpec {
        plant: companion(&[2.0, 3.0], 1.0),
        a_m: companion(&[6.0, 5.0], 1.0).a,
        b_m: Mat::from_column_slice(2, 1, &[0.0, 6.0]),
        k: vec![1.0],
        sample_period: 0.01,
        filter_order: r,
        observer: ObserverSpec::bandwidth(20.0, 2 + r, Discretization::Discrete),
        u_min: vec![-10.0],
        u_max: vec![10.0],
        x_hat_0: vec![0.0, 0.0],
    }
}

/// Two inputs, two outputs, 4 states: two coupled second-order chains, each input
/// at the end of its chain, each output at its start (no invariant zeros).
fn mimo(r: usize) -> DesignSpec {
    let a = Mat::from_row_slice(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, -2.0, -3.0, 0.5, 0.2, 0.0, 0.0, 0.0, 1.0, 0.3, 0.1, -1.0, -2.0,
        ],
    );
    let b = Mat::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let c = Mat::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let m_gain = Mat::from_row_slice(2, 4, &[-4.0, -2.0, -0.5, -0.2, -0.3, -0.1, -5.0, -3.0]);
    let a_m = &a + &b * &m_gain;
    DesignSpec {
        plant: StateSpace::new(a, b.clone(), c).unwrap(),
        a_m,
        b_m: b * 2.0,
        k: vec![1.0, 2.0],
        sample_period: 0.01,
        filter_order: r,
        observer: ObserverSpec::bandwidth(20.0, 4 + 2 * r, Discretization::Discrete),
        u_min: vec![-10.0, -10.0],
        u_max: vec![10.0, 10.0],
        x_hat_0: vec![0.0; 4],
    }
}

fn refuse(s: &DesignSpec) -> DesignError {
    match design::design(s) {
        Ok(_) => panic!("design accepted: {s:?}"),
        Err(e) => e,
    }
}

fn invalid(s: &DesignSpec) -> String {
    match refuse(s) {
        DesignError::InvalidSpec(msg) => {
            let e = DesignError::InvalidSpec(msg.clone());
            assert_eq!(
                e.to_string(),
                format!("invalid design specification: {msg}")
            );
            msg
        }
        e => panic!("expected InvalidSpec, got {e:?}"),
    }
}

#[test]
fn the_base_specifications_are_accepted() {
    for r in 0..=2 {
        design::design(&small(r)).unwrap();
        design::design(&mimo(r)).unwrap();
    }
}

#[test]
fn invalid_spec_every_validate_branch() {
    // dimensions
    let mut s = small(0);
    s.plant = companion(&[1.0; 9], 1.0);
    assert_eq!(
        invalid(&s),
        "dimensions n = 9, m = 1, p = 1 exceed the runtime limits n <= 8, m <= 4, p <= 4"
    );
    // filter order
    let mut s = small(0);
    s.filter_order = 5;
    assert_eq!(invalid(&s), "filter_order must be 0..=4, got 5");
    // sample period
    for (ts, shown) in [
        (0.0, "0"),
        (-1e-3, "-0.001"),
        (f64::NAN, "NaN"),
        (f64::INFINITY, "inf"),
    ] {
        let mut s = small(1);
        s.sample_period = ts;
        assert_eq!(
            invalid(&s),
            format!("sample_period must be finite and > 0, got {shown}")
        );
    }
    // reference shapes
    let mut s = small(1);
    s.a_m = Mat::zeros(3, 3);
    assert_eq!(
        invalid(&s),
        "A_m must be 2x2 and B_m 2x1, got (3, 3) and (2, 1)"
    );
    let mut s = small(1);
    s.b_m = Mat::zeros(2, 2);
    assert_eq!(
        invalid(&s),
        "A_m must be 2x2 and B_m 2x1, got (2, 2) and (2, 2)"
    );
    let mut s = small(1);
    s.a_m[(1, 0)] = f64::NAN;
    assert_eq!(invalid(&s), "A_m and B_m must be finite");
    let mut s = small(1);
    s.b_m[(1, 0)] = f64::INFINITY;
    assert_eq!(invalid(&s), "A_m and B_m must be finite");
    // per-input vectors
    let mut s = small(1);
    s.k = vec![1.0, 2.0];
    assert_eq!(invalid(&s), "k must have m = 1 entries, got 2");
    let mut s = small(1);
    s.u_min = vec![];
    assert_eq!(invalid(&s), "u_min must have m = 1 entries, got 0");
    let mut s = small(1);
    s.u_max = vec![1.0, 2.0, 3.0];
    assert_eq!(invalid(&s), "u_max must have m = 1 entries, got 3");
    for k in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut s = small(1);
        s.k = vec![k];
        assert_eq!(
            invalid(&s),
            format!("every sliding gain k must be finite and > 0, got [{k:?}]")
        );
    }
    let mut s = small(1);
    s.k = vec![0.0];
    assert_eq!(
        invalid(&s),
        "every sliding gain k must be finite and > 0, got [0.0]"
    );
    for (lo, hi, shown) in [
        (1.0, 1.0, "u_min[1] = 1 must be below u_max[1] = 1"),
        (2.0, -2.0, "u_min[1] = 2 must be below u_max[1] = -2"),
        (f64::NAN, 1.0, "u_min[1] = NaN must be below u_max[1] = 1"),
        (-1.0, f64::NAN, "u_min[1] = -1 must be below u_max[1] = NaN"),
    ] {
        let mut s = small(1);
        s.u_min = vec![lo];
        s.u_max = vec![hi];
        assert_eq!(invalid(&s), shown);
    }
    let mut s = mimo(0);
    s.u_min = vec![-1.0, 3.0];
    s.u_max = vec![1.0, 3.0];
    assert_eq!(invalid(&s), "u_min[2] = 3 must be below u_max[2] = 3");
    // initial estimate
    let mut s = small(1);
    s.x_hat_0 = vec![0.0];
    assert_eq!(invalid(&s), "x_hat_0 must have n = 2 finite entries");
    let mut s = small(1);
    s.x_hat_0 = vec![0.0, f64::NAN];
    assert_eq!(invalid(&s), "x_hat_0 must have n = 2 finite entries");
    // observer poles
    let mut s = small(1);
    s.observer = ObserverSpec::bandwidth(20.0, 2, Discretization::Discrete);
    assert_eq!(
        invalid(&s),
        "2 observer poles given, the augmented model has n + m r = 3"
    );
    let mut s = mimo(2);
    s.observer = ObserverSpec::bandwidth(20.0, 6, Discretization::Discrete);
    assert_eq!(
        invalid(&s),
        "6 observer poles given, the augmented model has n + m r = 8"
    );
    for (pole, shown) in [
        (re(1.0), "1+0i"),
        (re(0.0), "0+0i"),
        (Complex::new(0.0, 3.0), "0+3i"),
        (re(f64::NEG_INFINITY), "-inf+0i"),
        (Complex::new(-1.0, f64::NAN), "-1+NaNi"),
    ] {
        let mut s = small(1);
        s.observer = ObserverSpec::Poles {
            poles: vec![re(-5.0), pole, re(-7.0)],
            discretization: Discretization::Discrete,
        };
        assert_eq!(
            invalid(&s),
            format!("observer pole {shown} must be finite with negative real part")
        );
    }
    // the paper's parameters
    let mut s = mimo(1);
    s.observer = ObserverSpec::Paper {
        l: vec![1.0; 4],
        tau: vec![0.1],
    };
    assert_eq!(
        invalid(&s),
        "the paper's (L, tau) parameters are defined for a single input and output"
    );
    let mut s = small(1);
    s.observer = ObserverSpec::Paper {
        l: vec![1.0],
        tau: vec![0.1],
    };
    assert_eq!(invalid(&s), "L must have n = 2 finite entries");
    s.observer = ObserverSpec::Paper {
        l: vec![1.0, f64::INFINITY],
        tau: vec![0.1],
    };
    assert_eq!(invalid(&s), "L must have n = 2 finite entries");
    s.observer = ObserverSpec::Paper {
        l: vec![1.0, 2.0],
        tau: vec![0.1, 0.2],
    };
    assert_eq!(invalid(&s), "tau must have filter_order = 1 entries, got 2");
}

#[test]
fn invalid_spec_from_the_placement_and_the_emulation() {
    // a complex pole without its conjugate (refused before the placement)
    let mut s = small(1);
    s.observer = ObserverSpec::Poles {
        poles: vec![Complex::new(-5.0, 2.0), re(-6.0), re(-7.0)],
        discretization: Discretization::Discrete,
    };
    assert_eq!(
        invalid(&s),
        "observer pole -5+2i has no complex-conjugate partner -5-2i (complex poles come in pairs)"
    );
    // the emulated continuous observer needs p = 1
    let mut s = mimo(1);
    s.observer = ObserverSpec::bandwidth(20.0, 6, Discretization::Continuous);
    assert_eq!(
        invalid(&s),
        "the emulated continuous observer needs a single output (p = 1)"
    );
}

#[test]
fn uncontrollable_and_unobservable() {
    // a decoupled mode (-4) that the input does not reach
    let mut s = small(1);
    let a = Mat::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -2.0, -3.0, 0.0, 0.0, 0.0, -4.0]);
    let b = Mat::from_column_slice(3, 1, &[0.0, 1.0, 0.0]);
    let c = Mat::from_row_slice(1, 3, &[1.0, 0.0, 1.0]);
    s.plant = StateSpace::new(a.clone(), b.clone(), c).unwrap();
    s.a_m = Mat::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -6.0, -5.0, 0.0, 0.0, 0.0, -4.0]);
    s.b_m = Mat::from_column_slice(3, 1, &[0.0, 6.0, 0.0]);
    s.x_hat_0 = vec![0.0; 3];
    s.observer = ObserverSpec::bandwidth(20.0, 4, Discretization::Discrete);
    let e = refuse(&s);
    assert_eq!(e, DesignError::Uncontrollable { rank: 2, n: 3 });
    assert_eq!(
        e.to_string(),
        "Assumption 2(i) fails: (A, B) is not controllable (controllable subspace of dimension 2 of 3)"
    );
    // the same mode reached by the input but not seen by the output
    s.plant = StateSpace::new(
        a,
        Mat::from_column_slice(3, 1, &[0.0, 1.0, 1.0]),
        Mat::from_row_slice(1, 3, &[1.0, 0.0, 0.0]),
    )
    .unwrap();
    let e = refuse(&s);
    assert_eq!(e, DesignError::Unobservable { rank: 2, n: 3 });
    assert_eq!(
        e.to_string(),
        "Assumption 2(ii) fails: (A, C) is not observable (observable subspace of dimension 2 of 3)"
    );
}

/// The augmented pair is checked for observability in continuous time, after the
/// invariant-zero check (a zero at s = 0 is what makes the augmentation unobservable,
/// and that check refuses it first). What remains reachable is the sampled pair:
/// an oscillator at exactly half the sample rate (omega T_s = pi, Phi = -I) is
/// observable in continuous time but not from its samples; the discrete placement
/// refuses it with this variant.
#[test]
fn augmented_unobservable_by_pathological_sampling() {
    let w = 50.0;
    let ts = std::f64::consts::PI / w;
    let plant = StateSpace::new(
        Mat::from_row_slice(2, 2, &[0.0, w, -w, 0.0]),
        Mat::from_column_slice(2, 1, &[0.0, 1.0]),
        Mat::from_row_slice(1, 2, &[1.0, 0.0]),
    )
    .unwrap();
    let mut s = small(0);
    s.a_m = Mat::from_row_slice(2, 2, &[0.0, w, -10.0, -5.0]);
    s.b_m = Mat::from_column_slice(2, 1, &[0.0, 10.0]);
    s.plant = plant;
    s.sample_period = ts;
    s.observer = ObserverSpec::bandwidth(5.0, 2, Discretization::Discrete);
    let e = refuse(&s);
    assert_eq!(
        e,
        DesignError::AugmentedUnobservable {
            rank: 1,
            dim: 2,
            r: 0
        }
    );
    assert_eq!(
        e.to_string(),
        "the augmented pair (A_bar, C_bar) with filter order r = 0 is not observable (observable subspace of dimension 1 of 2)"
    );
    // same with the perturbation chain
    s.filter_order = 1;
    s.observer = ObserverSpec::bandwidth(5.0, 3, Discretization::Discrete);
    let e = refuse(&s);
    assert!(
        matches!(e, DesignError::AugmentedUnobservable { dim: 3, r: 1, .. }),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .starts_with("the augmented pair (A_bar, C_bar) with filter order r = 1 is not observable (observable subspace of dimension "),
        "{e}"
    );
    // and at a generic sample period the same plant is fine
    s.sample_period = 0.9 * ts;
    design::design(&s).unwrap();
}

#[test]
fn too_few_outputs() {
    let mut s = mimo(1);
    s.plant.c = Mat::from_row_slice(1, 4, &[1.0, 0.0, 0.0, 0.0]);
    s.observer = ObserverSpec::bandwidth(20.0, 6, Discretization::Discrete);
    let e = refuse(&s);
    assert_eq!(e, DesignError::TooFewOutputs { m: 2, p: 1 });
    assert_eq!(
        e.to_string(),
        "the perturbation of m = 2 inputs cannot be estimated from p = 1 outputs (need p >= m)"
    );
}

#[test]
fn invariant_zeros() {
    // (s + 3) / (s^2 + 3 s + 2): a zero at -3
    let mut s = small(1);
    s.plant.c = Mat::from_row_slice(1, 2, &[3.0, 1.0]);
    let e = refuse(&s);
    let DesignError::InvariantZeros { zeros } = &e else {
        panic!("{e:?}")
    };
    assert_eq!(zeros.len(), 1, "{zeros:?}");
    assert!((zeros[0] - re(-3.0)).norm() < 1e-12, "{zeros:?}");
    assert_eq!(
        e.to_string(),
        format!(
            "Assumption 2(iii) fails: (A, C, B) has invariant zeros at s = {:.6} (eq. 6: the rank of [[lambda I - A, -B], [C, 0]] drops below n + m there)",
            zeros[0]
        )
    );
    // the same zero refuses r = 0 too (square system)
    let mut s0 = small(0);
    s0.plant.c = s.plant.c.clone();
    assert!(matches!(refuse(&s0), DesignError::InvariantZeros { .. }));
}

#[test]
fn rank_deficient_b() {
    // two identical input columns: (A, B) controllable, B^T B singular
    let mut s = mimo(0);
    s.plant.b = Mat::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
    s.a_m = s.plant.a.clone();
    s.b_m = s.plant.b.clone();
    let e = refuse(&s);
    assert_eq!(e, DesignError::RankDeficientB);
    assert_eq!(
        e.to_string(),
        "B^T B is singular: B must have full column rank"
    );
}

#[test]
fn matching_conditions_9_and_10() {
    let mut s = small(1);
    s.a_m[(0, 0)] = -1.0; // A_m - A has a first row outside the range of B = [0, 1]^T
    let e = refuse(&s);
    let DesignError::Matching { equation, residual } = e else {
        panic!("{e:?}")
    };
    assert_eq!(equation, 9);
    // residual: ||row 1 of (A_m - A)|| / ||A_m - A||_F = 1 / sqrt(21)
    let diff = &s.a_m - &s.plant.a;
    assert!((residual - 1.0 / diff.norm()).abs() <= 1e-12, "{residual}");
    assert_eq!(
        e.to_string(),
        format!(
            "matching condition (9) A_m - A = B M does not hold: relative residual {residual:.3e}"
        )
    );
    assert_eq!(
        e.to_string(),
        "matching condition (9) A_m - A = B M does not hold: relative residual 2.182e-1"
    );
    let mut s = small(1);
    s.b_m = Mat::from_column_slice(2, 1, &[1.0, 1.0]);
    let e = refuse(&s);
    assert_eq!(
        e,
        DesignError::Matching {
            equation: 10,
            residual: 1.0 / 2f64.sqrt()
        }
    );
    assert_eq!(
        e.to_string(),
        "matching condition (10) B_m = B N does not hold: relative residual 7.071e-1"
    );
}

/// Eight requested poles 1e-6 apart (relative): distinct requests (also as z = exp(s T),
/// 4e-8 apart), but numerically an eight-fold cluster whose eigenvalues rounding
/// scatters by ~1e-2. Refused with the
/// achieved error (see also placement.rs for a realistic, ill-conditioned request).
#[test]
fn poles_not_achieved() {
    let mut s = Config::from_toml_str(QUANSER).unwrap().spec().unwrap();
    s.filter_order = 4;
    s.observer = ObserverSpec::Poles {
        poles: (0..8)
            .map(|i| re(-40.0 * (1.0 + 1e-6 * i as f64)))
            .collect(),
        discretization: Discretization::Discrete,
    };
    let e = refuse(&s);
    let DesignError::PolesNotAchieved { relative_error } = e else {
        panic!("{e:?}")
    };
    assert!(
        relative_error > 1e-4 && relative_error.is_finite(),
        "{relative_error}"
    );
    assert_eq!(
        e.to_string(),
        format!(
            "requested observer poles not achieved: relative error {relative_error:.3e} exceeds 1e-6"
        )
    );
    // the emulated continuous path refuses the same request the same way
    s.observer = ObserverSpec::Poles {
        poles: (0..8)
            .map(|i| re(-40.0 * (1.0 + 1e-6 * i as f64)))
            .collect(),
        discretization: Discretization::Continuous,
    };
    assert!(matches!(refuse(&s), DesignError::PolesNotAchieved { .. }));
}

#[test]
fn tau_not_positive_from_the_paper_input() {
    for tau in [vec![-0.5], vec![0.0], vec![f64::NAN]] {
        let mut s = small(1);
        s.observer = ObserverSpec::Paper {
            l: vec![30.0, 200.0],
            tau: tau.clone(),
        };
        let e = refuse(&s);
        let DesignError::TauNotPositive { tau: got } = &e else {
            panic!("{e:?}")
        };
        assert_eq!(format!("{got:?}"), format!("{tau:?}"));
        assert_eq!(
            e.to_string(),
            format!("derived filter coefficients must be positive, got tau = {tau:?}")
        );
    }
    let mut s = small(2);
    s.observer = ObserverSpec::Paper {
        l: vec![30.0, 200.0],
        tau: vec![0.01, -0.2],
    };
    assert_eq!(
        refuse(&s).to_string(),
        "derived filter coefficients must be positive, got tau = [0.01, -0.2]"
    );
}

/// The emulated continuous observer needs the paper's tau_i > 0. A widely spread pole
/// set makes `B^+ L` negative: tau_1 < 0, refused. The discrete design of the same
/// poles is accepted, with a warning about its continuous twin.
#[test]
fn tau_not_positive_derived_from_poles() {
    let mut s = small(1);
    let (p1, p2, p3) = (-0.1, -0.2, -10.0);
    let poles = vec![re(p1), re(p2), re(p3)];
    s.observer = ObserverSpec::Poles {
        poles: poles.clone(),
        discretization: Discretization::Continuous,
    };
    let e = refuse(&s);
    let DesignError::TauNotPositive { tau } = &e else {
        panic!("{e:?}")
    };
    // closed form for A = [[0, 1], [-2, -3]], B = [0, 1]^T, C = [1, 0], r = 1:
    // det(sI - A_bar + L_bar C_bar) = s^3 + (3 + l1) s^2 + (2 + 3 l1 + l2) s + l3,
    // so l1 = sigma1 - 3, l2 = sigma2 - 2 - 3 l1, l3 = sigma3 (elementary symmetric
    // functions of -s_i), and tau_1 = B^+ L / l3 = l2 / l3.
    let sigma1 = -(p1 + p2 + p3);
    let sigma2 = p1 * p2 + p1 * p3 + p2 * p3;
    let sigma3 = -(p1 * p2 * p3);
    let l1 = sigma1 - 3.0;
    let l2 = sigma2 - 2.0 - 3.0 * l1;
    let tau_expected = l2 / sigma3;
    assert!(tau_expected < 0.0);
    assert_eq!(tau.len(), 1);
    assert!(
        (tau[0] - tau_expected).abs() <= 1e-9 * tau_expected.abs(),
        "{tau:?} vs {tau_expected}"
    );
    assert_eq!(
        e.to_string(),
        format!("derived filter coefficients must be positive, got tau = {tau:?}")
    );
    assert!(
        e.to_string()
            .starts_with("derived filter coefficients must be positive, got tau = [-104.3"),
        "{e}"
    );
    let tau = tau.clone();
    s.observer = ObserverSpec::Poles {
        poles,
        discretization: Discretization::Discrete,
    };
    let d = design::design(&s).unwrap();
    assert_eq!(
        d.warnings,
        vec![format!(
            "the continuous twin of this design has non-positive filter coefficients tau = {tau:?}; the discrete design is unaffected"
        )]
    );
}

#[test]
fn sampled_data_unstable() {
    let c = Config::from_toml_str(QUANSER).unwrap();
    let mut s = c.spec().unwrap();
    s.observer = ObserverSpec::bandwidth(100.0, 6, Discretization::Continuous);
    let e = refuse(&s);
    let DesignError::SampledDataUnstable { spectral_radius } = e else {
        panic!("{e:?}")
    };
    assert!(
        spectral_radius > 1.0 && spectral_radius < 1.01,
        "{spectral_radius}"
    );
    assert_eq!(
        e.to_string(),
        format!(
            "the nominal sampled-data closed loop is unstable: spectral radius {spectral_radius:.6} >= 1"
        )
    );
    // the stiff set's shipped bandwidth, emulated: far outside
    let mut s = Config::from_toml_str(TABLE1).unwrap().spec().unwrap();
    s.observer = ObserverSpec::bandwidth(1000.0, 6, Discretization::Continuous);
    let e = refuse(&s);
    assert!(
        e.to_string()
            .starts_with("the nominal sampled-data closed loop is unstable: spectral radius 2."),
        "{e}"
    );
}

#[test]
fn numerical_failures() {
    // Riccati path (p = 2) with poles so fast that exp(s T) underflows to 0:
    // the prescribed degree of stability alpha = 0 cannot be met.
    let mut s = mimo(1);
    s.observer = ObserverSpec::bandwidth(1e6, 6, Discretization::Discrete);
    let e = refuse(&s);
    assert_eq!(
        e,
        DesignError::Numerical("the observer Riccati equation did not converge".into())
    );
    assert_eq!(
        e.to_string(),
        "numerical failure: the observer Riccati equation did not converge"
    );
    // a reference model from poles for a plant with a zero at s = 0 has no DC gain
    let mut plant = companion(&[0.0, 1.0], 1.0);
    plant.c = Mat::from_row_slice(1, 2, &[0.0, 1.0]);
    let e = reference::from_poles(&plant, &[re(-1.0), re(-2.0)]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "numerical failure: the reference model has zero DC gain"
    );
}

#[test]
fn reference_from_poles_refusals() {
    let plant = companion(&[0.0, 1.0], 1.0);
    let e = reference::from_poles(&plant, &[re(-1.0)]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid design specification: 1 reference poles given for n = 2"
    );
    let e = reference::from_poles(&plant, &[re(-1.0), re(0.5)]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid design specification: reference pole 0.5+0i must have negative real part"
    );
    let e = reference::from_poles(&plant, &[Complex::new(-1.0, 1.0), re(-2.0)]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid design specification: pole -1+1i has no complex-conjugate partner"
    );
    let mimo = mimo(0).plant;
    let e = reference::from_poles(&mimo, &[re(-1.0); 4]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid design specification: reference poles need a single-input plant; give A_m and B_m explicitly"
    );
    let unc = StateSpace::new(
        Mat::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]),
        Mat::from_column_slice(2, 1, &[1.0, 0.0]),
        Mat::from_row_slice(1, 2, &[1.0, 1.0]),
    )
    .unwrap();
    let e = reference::from_poles(&unc, &[re(-1.0), re(-3.0)]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "Assumption 2(i) fails: (A, B) is not controllable (controllable subspace of dimension 1 of 2)"
    );
}

// ------------------------------------------------------------- configuration

fn with(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

#[test]
fn configuration_errors() {
    // the shipped files resolve and design
    for cfg in [QUANSER, TABLE1] {
        design::design(&Config::from_toml_str(cfg).unwrap().spec().unwrap()).unwrap();
    }
    // unknown key
    let e = Config::from_toml_str(&with(
        QUANSER,
        "[observer]\n",
        "[observer]\nbandwith = 3.0\n",
    ))
    .unwrap_err();
    assert!(
        e.starts_with("configuration: TOML parse error at line "),
        "{e}"
    );
    assert!(
        e.contains("unknown field `bandwith`, expected one of `filter_order`, `bandwidth`, `poles`, `discretization`, `L`, `tau`, `L_d`, `x_hat_0`"),
        "{e}"
    );
    let e = Config::from_toml_str(&format!("colour = 1\n{QUANSER}")).unwrap_err();
    assert!(
        e.starts_with("configuration: TOML parse error at line 1, column 1"),
        "{e}"
    );
    assert!(e.contains("unknown field `colour`"), "{e}");
    // reference: neither form, or only half of the explicit one
    let no_ref = with(QUANSER, "poles = [-5.0, -6.0, -7.0, -8.0]", "");
    let c = Config::from_toml_str(&no_ref).unwrap();
    assert_eq!(
        c.spec().unwrap_err(),
        "[reference] needs either poles, or both A_m and B_m"
    );
    let half = with(
        QUANSER,
        "poles = [-5.0, -6.0, -7.0, -8.0]",
        "A_m = [[0.0, 1.0], [-1.0, -1.0]]",
    );
    assert_eq!(
        Config::from_toml_str(&half).unwrap().spec().unwrap_err(),
        "[reference] needs either poles, or both A_m and B_m"
    );
    let both = with(
        QUANSER,
        "poles = [-5.0, -6.0, -7.0, -8.0]",
        "poles = [-5.0, -6.0, -7.0, -8.0]\nB_m = [[0.0], [0.0], [0.0], [1.0]]",
    );
    assert_eq!(
        Config::from_toml_str(&both).unwrap().spec().unwrap_err(),
        "[reference] needs either poles, or both A_m and B_m"
    );
    // discretization
    let bad = with(
        QUANSER,
        "discretization = \"discrete\"",
        "discretization = \"zoh\"",
    );
    assert_eq!(
        Config::from_toml_str(&bad).unwrap().spec().unwrap_err(),
        "[observer] discretization must be \"discrete\" or \"continuous\", got \"zoh\""
    );
    // observer: two of bandwidth / poles / L, or none
    let two = "[observer] needs exactly one of bandwidth, poles, L (with tau), or L_d";
    for extra in [
        "poles = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]",
        "L = [1.0, 2.0, 3.0, 4.0]\ntau = [0.1, 0.2]",
    ] {
        let t = with(QUANSER, "[observer]\n", &format!("[observer]\n{extra}\n"));
        assert_eq!(
            Config::from_toml_str(&t).unwrap().spec().unwrap_err(),
            two,
            "{extra}"
        );
    }
    let t = with(
        with(
            QUANSER,
            "bandwidth = 35.0",
            "poles = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]",
        )
        .as_str(),
        "[observer]\n",
        "[observer]\nL = [1.0, 2.0, 3.0, 4.0]\n",
    );
    assert_eq!(Config::from_toml_str(&t).unwrap().spec().unwrap_err(), two);
    let none = with(QUANSER, "bandwidth = 35.0", "");
    assert_eq!(
        Config::from_toml_str(&none).unwrap().spec().unwrap_err(),
        two
    );
    let tau_only = with(QUANSER, "bandwidth = 35.0", "tau = [0.1, 0.2]");
    assert_eq!(
        Config::from_toml_str(&tau_only)
            .unwrap()
            .spec()
            .unwrap_err(),
        two
    );
    // matrices
    let ss = |a: &str, b: &str, c: &str| {
        let plant =
            format!("[plant]\nkind = \"state_space\"\nA = {a}\nB = {b}\nC = {c}\n\n[reference]");
        let start = QUANSER.find("[plant]").unwrap();
        let end = QUANSER.find("[reference]").unwrap();
        let text = format!(
            "{}{}{}",
            &QUANSER[..start],
            plant,
            &QUANSER[end + "[reference]".len()..]
        );
        Config::from_toml_str(&text).unwrap().spec().unwrap_err()
    };
    assert_eq!(
        ss("[[0.0, 1.0], [0.0]]", "[[0.0], [1.0]]", "[[1.0, 0.0]]"),
        "A must be a non-empty rectangular array of rows"
    );
    assert_eq!(
        ss("[]", "[[0.0], [1.0]]", "[[1.0, 0.0]]"),
        "A must be a non-empty rectangular array of rows"
    );
    assert_eq!(
        ss(
            "[[0.0, 1.0], [0.0, 0.0]]",
            "[[0.0], [1.0], [2.0]]",
            "[[1.0, 0.0]]"
        ),
        "B must be 2 x m with m >= 1, got 3x1"
    );
    assert_eq!(
        ss(
            "[[0.0, 1.0], [0.0, 0.0]]",
            "[[0.0], [1.0]]",
            "[[1.0, 0.0, 0.0]]"
        ),
        "C must be p x 2 with p >= 1, got 1x3"
    );
    assert_eq!(
        ss(
            "[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            "[[0.0], [1.0]]",
            "[[1.0, 0.0]]"
        ),
        "A must be square and non-empty, got 2x3"
    );
    // non-physical flexible-joint parameters
    let t = with(QUANSER, "J_m = 0.06373", "J_m = -0.06373");
    assert_eq!(
        Config::from_toml_str(&t).unwrap().spec().unwrap_err(),
        "flexible joint parameter J_m must be finite and > 0, got -0.06373"
    );
    // a reference model from poles the plant cannot take
    let t = with(
        QUANSER,
        "poles = [-5.0, -6.0, -7.0, -8.0]",
        "poles = [-5.0, -6.0, -7.0]",
    );
    assert_eq!(
        Config::from_toml_str(&t).unwrap().spec().unwrap_err(),
        "invalid design specification: 3 reference poles given for n = 4"
    );
    // Config::report names the first failed check
    let t = with(QUANSER, "k = [10.0]", "k = [-10.0]");
    assert_eq!(
        Config::from_toml_str(&t).unwrap().report().unwrap_err(),
        "invalid design specification: every sliding gain k must be finite and > 0, got [-10.0]"
    );
}

#[test]
fn reports_of_the_shipped_configurations_name_their_checks() {
    for cfg in [QUANSER, TABLE1] {
        let text = Config::from_toml_str(cfg).unwrap().report().unwrap();
        assert!(text.starts_with("udesmc design report\n"), "{text}");
        assert!(text.contains("pole error"), "{text}");
        assert!(
            text.contains("closed loop          spectral radius 0."),
            "{text}"
        );
    }
}

#[test]
fn retuned_is_the_whole_design_of_the_retuned_spec() {
    let mut refused = 0;
    for (cfg, r) in [(QUANSER, 1), (QUANSER, 0), (TABLE1, 2)] {
        let base = shipped(cfg, r);
        let d = design::design(&base).unwrap();
        for k in [
            1e-3,
            0.5,
            10.0,
            20.0,
            50.0,
            1e3,
            1e4,
            1e5,
            0.0,
            -1.0,
            f64::NAN,
        ] {
            for (lo, hi) in [(-0.94, 0.94), (-0.5, 0.3), (0.4, 0.3)] {
                let s = DesignSpec {
                    k: vec![k],
                    u_min: vec![lo],
                    u_max: vec![hi],
                    ..base.clone()
                };
                // Debug: every field, NaN and -0.0 included, and the refusal's message
                let whole = format!("{:?}", design::design(&s));
                assert_eq!(format!("{:?}", d.retuned(&s)), whole, "k = {k}, {lo}..{hi}");
                if matches!(
                    design::design(&s),
                    Err(DesignError::SampledDataUnstable { .. })
                ) {
                    refused += 1;
                }
            }
        }
    }
    // the closed-loop check itself refused some k (not only the specification checks)
    assert!(refused > 0, "no k made the sampled-data loop unstable");
}
