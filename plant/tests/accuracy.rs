//! Integration accuracy against an independent reference: classic RK4 with
//! h = 1e-6 s (tests/common), Kahan-compensated, written from the equations of
//! motion, not from the crate. Requirement: |q_l - q_l_ref| <= 1e-9 rad over 4 s
//! of 1 ms communication steps with a square + sine current, for both sets.

mod common;

use flexjoint::physics::{Integrator, JointParams, JointState};

fn as_array(p: &JointParams) -> common::P {
    [p.k_t, p.k_s, p.j_m, p.d_m, p.j_l, p.d_l, p.mgl]
}

/// Square wave (period 0.5 s) plus a sine, scaled so that the link swings by
/// about a radian for either set (the torque K_t i is the same; for the 2DSFJ
/// set the 0.94 A limit clips the peaks when the limit is applied).
fn command(p: &JointParams, t: f64) -> f64 {
    let amp = 1.0 * 8.925 / p.k_t;
    let square = if (t / 0.25).floor() as i64 % 2 == 0 {
        amp
    } else {
        -0.7 * amp
    };
    square + 0.3 * amp * (3.0 * t).sin()
}

/// Runs the crate's integrator and the reference side by side over the given
/// communication steps; returns (max |q_l error|, max |state error|, final state).
fn compare(p: &JointParams, steps: &[f64], ref_h: f64, limit: bool) -> (f64, f64, JointState) {
    let pa = as_array(p);
    let mut integ = Integrator::new();
    let mut s = JointState {
        q_l: 0.1,
        dq_l: -0.2,
        q_m: 0.05,
        dq_m: 0.3,
    };
    let mut xr = s.to_array();
    let mut comp = [0.0; 4];
    let (mut e_q, mut e_x) = (0.0f64, 0.0f64);
    let mut t = 0.0;
    for &h in steps {
        let u = command(p, t);
        let i = if limit { p.applied_current(u, 0.0) } else { u };
        integ.advance(&mut s, p, i, h);
        let n = (h / ref_h).round().max(1.0) as usize;
        common::rk4(&pa, &mut xr, &mut comp, i, h / n as f64, n);
        e_q = e_q.max((s.q_l - xr[0]).abs());
        let x = s.to_array();
        for k in 0..4 {
            e_x = e_x.max((x[k] - xr[k]).abs() / (1.0 + xr[k].abs()));
        }
        t += h;
    }
    (e_q, e_x, s)
}

#[test]
fn quanser_2dsfj_matches_reference_to_1e9_over_4s() {
    let p = JointParams::quanser_2dsfj();
    let (e_q, e_x, s) = compare(&p, &[1e-3; 4000], 1e-6, true);
    println!("2DSFJ: max |q_l err| = {e_q:e}, max state err = {e_x:e}, final {s:?}");
    assert!(e_q <= 1e-9, "q_l error {e_q:e}");
    assert!(e_x <= 1e-8, "state error {e_x:e}");
    // measured: a few 1e-15; guard against regressions with margin
    assert!(e_q <= 1e-12 && e_x <= 1e-11, "regression: {e_q:e}, {e_x:e}");
    // the test is not trivial: the link moved (and the current limit clipped)
    assert!(s.q_l.abs() > 0.05);
}

#[test]
fn paper_table1_stiff_matches_reference_to_1e9_over_4s() {
    let p = JointParams::paper_table1();
    let (e_q, e_x, s) = compare(&p, &[1e-3; 4000], 1e-6, false);
    println!("Table 1: max |q_l err| = {e_q:e}, max state err = {e_x:e}, final {s:?}");
    assert!(e_q <= 1e-9, "q_l error {e_q:e}");
    assert!(e_x <= 1e-8, "state error {e_x:e}");
    // measured: a few 1e-15; guard against regressions with margin
    assert!(e_q <= 1e-12 && e_x <= 1e-11, "regression: {e_q:e}, {e_x:e}");
    assert!(s.q_l.abs() > 0.05);
}

#[test]
fn reference_is_converged() {
    // Richardson-style check of the reference itself over 1 s of the stiff set:
    // halving its step changes q_l by far less than the 1e-9 budget.
    let p = JointParams::paper_table1();
    let pa = as_array(&p);
    let run = |h: f64| {
        let mut x = [0.1, -0.2, 0.05, 0.3];
        let mut c = [0.0; 4];
        let n = (1e-3 / h).round() as usize;
        for k in 0..1000 {
            common::rk4(&pa, &mut x, &mut c, command(&p, k as f64 * 1e-3), h, n);
        }
        x
    };
    let (a, b) = (run(2e-6), run(1e-6));
    assert!((a[0] - b[0]).abs() < 1e-11, "{a:?} vs {b:?}");
}

#[test]
fn variable_and_long_communication_steps_match_reference() {
    // irregular steps, including ones longer than the 1 ms substep bound
    let pattern = [1e-3, 3.7e-4, 5e-3, 2.5e-4, 1.3e-2, 1e-3, 7.77e-4];
    let steps: Vec<f64> = pattern.iter().cycle().take(140).copied().collect();
    for p in [JointParams::quanser_2dsfj(), JointParams::paper_table1()] {
        let (e_q, _, _) = compare(&p, &steps, 1e-6, true);
        println!("K_t = {}: irregular steps, max |q_l err| = {e_q:e}", p.k_t);
        assert!(e_q <= 1e-9, "q_l error {e_q:e}");
    }
}

#[test]
fn twenty_seconds_at_1ms_is_cheap() {
    for p in [JointParams::quanser_2dsfj(), JointParams::paper_table1()] {
        let mut integ = Integrator::new();
        let mut s = JointState::default();
        let t0 = std::time::Instant::now();
        for k in 0..20_000 {
            let i = p.applied_current(command(&p, k as f64 * 1e-3), 0.0);
            integ.advance(&mut s, &p, i, 1e-3);
        }
        let dt = t0.elapsed();
        println!("K_t = {}: 20 s at 1 ms in {dt:?}", p.k_t);
        assert!(s.is_finite());
        // well under a second even in a debug build (release: a few ms)
        assert!(dt.as_secs_f64() < 1.0, "{dt:?}");
    }
}

#[test]
fn strong_gravity_load_matches_reference() {
    // MgL / J_l = 50 s^-2 (50 times the paper's), large swings: the interpolated
    // nonlinearity, not only the exact linear part, is exercised.
    for base in [JointParams::quanser_2dsfj(), JointParams::paper_table1()] {
        let p = JointParams {
            mgl: 50.0 * base.j_l,
            ..base
        };
        let (e_q, e_x, s) = compare(&p, &[1e-3; 2000], 1e-6, false);
        println!(
            "K_t = {}, MgL = {}: max |q_l err| = {e_q:e}, state {e_x:e}, final {s:?}",
            p.k_t, p.mgl
        );
        assert!(e_q <= 1e-9 && e_x <= 1e-8, "{e_q:e} {e_x:e}");
    }
}

#[test]
fn nonlinear_treatment_converges_at_high_order() {
    // One propagator substep of h (not split) over 1 s, strong gravity, large
    // swing: the error of the interpolated nonlinearity falls faster than h^4
    // (measured about h^5: 4e-9, 1.3e-10, 3.8e-12, 7e-14 for h = 100 .. 12.5 ms).
    let base = JointParams::quanser_2dsfj();
    let p = JointParams {
        mgl: 10.0 * base.j_l,
        ..base
    };
    let x0 = JointState {
        q_l: 2.0,
        dq_l: 1.0,
        q_m: 2.5,
        dq_m: 0.0,
    };
    let mut xr = x0.to_array();
    let mut comp = [0.0; 4];
    common::rk4(&as_array(&p), &mut xr, &mut comp, 0.1, 1e-6, 1_000_000);
    let errs: Vec<f64> = [0.1, 0.05, 0.025]
        .iter()
        .map(|&h| {
            let prop = flexjoint::physics::Propagator::new(&p, h);
            let mut s = x0;
            for _ in 0..(1.0 / h).round() as usize {
                prop.step(&mut s, 0.1);
            }
            (s.q_l - xr[0]).abs()
        })
        .collect();
    println!("errors at h = 100, 50, 25 ms: {errs:?}");
    assert!(errs[0] < 1e-8 && errs[2] < 1e-10, "{errs:?}");
    assert!(
        errs[0] / errs[1] > 16.0 && errs[1] / errs[2] > 16.0,
        "{errs:?}"
    );
}
