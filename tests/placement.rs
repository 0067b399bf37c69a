//! Pole placement on the shipped, badly scaled phase-variable models (core issue:
//! "the achieved discrete eigenvalues must match the requested ones to a relative
//! error of 1e-6, tested for r = 0..4 on both shipped parameter sets"), and
//! placement gains against closed forms and the paper's parameter structure.
//!
//! Every eigenvalue here is recomputed from the designed matrices
//! (`linalg::eigenvalues` of `F` or of `A_bar - L_bar C_bar`); `Design::pole_error`
//! is only compared with, never trusted.

use nalgebra::{Complex, DMatrix};
use udesmc::config::Config;
use udesmc::design::linalg::{self, Mat};
use udesmc::design::model::companion;
use udesmc::design::{
    self, Design, DesignError, DesignSpec, Discretization, ObserverSpec, checks, observer,
};

type C64 = Complex<f64>;

const QUANSER: &str = include_str!("../configs/quanser-2dsfj.toml");
const TABLE1: &str = include_str!("../configs/paper-table1.toml");
const TOL: f64 = 1e-6;

fn re(x: f64) -> C64 {
    Complex::new(x, 0.0)
}

/// The shipped configuration with the filter order and observer replaced.
fn spec(cfg: &str, r: usize, poles: Vec<C64>, discretization: Discretization) -> DesignSpec {
    let mut s = Config::from_toml_str(cfg).unwrap().spec().unwrap();
    s.filter_order = r;
    s.observer = ObserverSpec::Poles {
        poles,
        discretization,
    };
    s
}

fn dim(cfg: &str, r: usize) -> usize {
    4 + r * Config::from_toml_str(cfg)
        .unwrap()
        .plant_model()
        .unwrap()
        .m()
}

/// The plant's fastest real pole (the stiff set's motor pole, about -4831.5 rad/s).
fn fast_pole(cfg: &str) -> f64 {
    let plant = Config::from_toml_str(cfg).unwrap().plant_model().unwrap();
    linalg::eigenvalues(&plant.a)
        .iter()
        .filter(|z| z.im == 0.0)
        .map(|z| z.re)
        .fold(0.0, f64::min)
}

/// Worst relative error of an assignment of each requested pole to its own achieved
/// eigenvalue (nearest unused one; for distinct requests). Infinity on a size mismatch.
fn individual_error(achieved: &[C64], requested: &[C64]) -> f64 {
    if achieved.len() != requested.len() {
        return f64::INFINITY;
    }
    let mut free = achieved.to_vec();
    let mut worst: f64 = 0.0;
    for p in requested {
        let (i, d) = free
            .iter()
            .enumerate()
            .map(|(i, z)| (i, (z - p).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        free.swap_remove(i);
        worst = worst.max(d / p.norm());
    }
    worst
}

fn discrete(poles: &[C64], ts: f64) -> Vec<C64> {
    poles.iter().map(|s| (s * ts).exp()).collect()
}

/// `-w (1 + 0.15 i)`, i = 0..dim-1.
fn distinct_real(w: f64, dim: usize) -> Vec<C64> {
    (0..dim).map(|i| re(-w * (1.0 + 0.15 * i as f64))).collect()
}

/// Complex pairs `-w (1 + 0.2 k) (0.8 +/- 0.6 j)` (damping 0.8), plus one real pole
/// `-0.9 w` when `dim` is odd.
fn with_pairs(w: f64, dim: usize) -> Vec<C64> {
    let mut v = Vec::new();
    for k in 0..dim / 2 {
        let s = Complex::new(-0.8, 0.6) * (w * (1.0 + 0.2 * k as f64));
        v.push(s);
        v.push(s.conj());
    }
    if dim % 2 == 1 {
        v.push(re(-0.9 * w));
    }
    v
}

/// Design, then check every individual discrete eigenvalue of `F` (distinct poles) or
/// the cluster centres (coincident poles) against `exp(s T_s)`. Returns the error
/// (or the refusal, as text).
fn check_discrete(s: &DesignSpec, coincident: bool) -> Result<(Design, f64), String> {
    let d = design::design(s).map_err(|e| format!("refused: {e}"))?;
    let poles = match &s.observer {
        ObserverSpec::Poles { poles, .. } => poles.clone(),
        _ => unreachable!(),
    };
    let zs = discrete(&poles, s.sample_period);
    let achieved = linalg::eigenvalues(&d.f);
    let err = if coincident {
        checks::pole_error(&achieved, &zs)
    } else {
        individual_error(&achieved, &zs)
    };
    if err.is_nan() || err > TOL || d.pole_error.is_nan() || d.pole_error > TOL {
        return Err(format!(
            "discrete pole error {err:.3e} (reported {:.3e})",
            d.pole_error
        ));
    }
    Ok((d, err))
}

/// The continuous twin computed by every single-output design: `eig(A_bar - L_bar C_bar)`
/// against the requested `s_i`.
fn continuous_error(d: &Design, poles: &[C64], coincident: bool) -> f64 {
    let pp = d.paper.as_ref().expect("single-output designs carry L_bar");
    let a_o = &d.augmented.a - &pp.l_bar * &d.augmented.c;
    let achieved = linalg::eigenvalues(&a_o);
    if coincident {
        checks::pole_error(&achieved, poles)
    } else {
        individual_error(&achieved, poles)
    }
}

struct Case {
    name: &'static str,
    cfg: &'static str,
    /// Continuous poles for filter order r.
    poles: fn(usize) -> Vec<C64>,
    coincident: bool,
    /// Filter orders for which the request is beyond double precision (see
    /// `ill_conditioned_request_is_refused_with_its_number`): refused, not accepted.
    refused: &'static [usize],
}

fn q_coincident(dim: usize) -> Vec<C64> {
    vec![re(-35.0); dim]
}
fn q_coincident_100(dim: usize) -> Vec<C64> {
    vec![re(-100.0); dim]
}
fn q_distinct(dim: usize) -> Vec<C64> {
    distinct_real(50.0, dim)
}
fn q_pairs(dim: usize) -> Vec<C64> {
    with_pairs(50.0, dim)
}
fn t_coincident(dim: usize) -> Vec<C64> {
    vec![re(-1000.0); dim]
}
fn t_distinct(dim: usize) -> Vec<C64> {
    distinct_real(1000.0, dim)
}
fn t_pairs(dim: usize) -> Vec<C64> {
    with_pairs(1000.0, dim)
}
fn t_fast_coincident(dim: usize) -> Vec<C64> {
    let mut v = vec![re(fast_pole(TABLE1))];
    v.extend(vec![re(-50.0); dim - 1]);
    v
}
fn t_fast_distinct(dim: usize) -> Vec<C64> {
    let mut v = vec![re(fast_pole(TABLE1))];
    v.extend(distinct_real(50.0, dim - 1));
    v
}
fn t_fast_pairs(dim: usize) -> Vec<C64> {
    let mut v = vec![re(fast_pole(TABLE1))];
    v.extend(with_pairs(50.0, dim - 1));
    v
}

const CASES: &[Case] = &[
    Case {
        name: "2dsfj, all at -35 (shipped)",
        cfg: QUANSER,
        poles: q_coincident,
        coincident: true,
        refused: &[],
    },
    Case {
        name: "2dsfj, all at -100",
        cfg: QUANSER,
        poles: q_coincident_100,
        coincident: true,
        refused: &[],
    },
    Case {
        name: "2dsfj, -50 (1 + 0.15 i)",
        cfg: QUANSER,
        poles: q_distinct,
        coincident: false,
        refused: &[],
    },
    Case {
        name: "2dsfj, complex pairs at 50",
        cfg: QUANSER,
        poles: q_pairs,
        coincident: false,
        refused: &[],
    },
    Case {
        name: "table1, all at -1000 (shipped)",
        cfg: TABLE1,
        poles: t_coincident,
        coincident: true,
        refused: &[],
    },
    Case {
        name: "table1, -1000 (1 + 0.15 i)",
        cfg: TABLE1,
        poles: t_distinct,
        coincident: false,
        refused: &[4],
    },
    Case {
        name: "table1, complex pairs at 1000",
        cfg: TABLE1,
        poles: t_pairs,
        coincident: false,
        refused: &[],
    },
    Case {
        name: "table1, fast pole + all at -50",
        cfg: TABLE1,
        poles: t_fast_coincident,
        coincident: true,
        refused: &[],
    },
    Case {
        name: "table1, fast pole + -50 (1 + 0.15 i)",
        cfg: TABLE1,
        poles: t_fast_distinct,
        coincident: false,
        refused: &[],
    },
    Case {
        name: "table1, fast pole + complex pairs at 50",
        cfg: TABLE1,
        poles: t_fast_pairs,
        coincident: false,
        refused: &[],
    },
];

/// The core requirement: discrete design on both shipped sets, r = 0..4, coincident
/// (cluster centres) and distinct (each eigenvalue) pole sets, relative error <= 1e-6.
#[test]
fn discrete_placement_on_shipped_sets_r0_to_r4() {
    let mut failures = Vec::new();
    for case in CASES {
        let mut worst: f64 = 0.0;
        let mut per_r = Vec::new();
        for r in 0..=4 {
            let poles = (case.poles)(dim(case.cfg, r));
            let s = spec(case.cfg, r, poles, Discretization::Discrete);
            if case.refused.contains(&r) {
                match design::design(&s) {
                    Err(DesignError::PolesNotAchieved { relative_error }) => {
                        per_r.push(format!("refused({relative_error:.1e})"));
                    }
                    other => failures.push(format!(
                        "{} r = {r}: expected a PolesNotAchieved refusal, got {:?}",
                        case.name,
                        other.map(|d| d.pole_error)
                    )),
                }
                continue;
            }
            match check_discrete(&s, case.coincident) {
                Ok((_, err)) => {
                    per_r.push(format!("{err:.1e}"));
                    worst = worst.max(err);
                }
                Err(e) => {
                    per_r.push("FAIL".into());
                    failures.push(format!("{} r = {r}: {e}", case.name));
                }
            }
        }
        println!(
            "discrete  {:<42} worst {worst:.2e}  per r: {}",
            case.name,
            per_r.join(" ")
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The shipped configurations as they are (observer from the file) place their poles.
#[test]
fn shipped_configurations_as_is() {
    for (cfg, w) in [(QUANSER, 35.0), (TABLE1, 1000.0)] {
        let c = Config::from_toml_str(cfg).unwrap();
        assert_eq!(c.observer.bandwidth, Some(w));
        let s = c.spec().unwrap();
        let d = design::design(&s).unwrap();
        let zs = vec![re((-w * s.sample_period).exp()); d.f.nrows()];
        assert_eq!(d.requested_poles, zs);
        let err = checks::pole_error(&linalg::eigenvalues(&d.f), &zs);
        assert!(err <= TOL, "{}: {err:.3e}", c.name);
    }
}

/// The continuous design every single-output specification carries (the paper's L_bar):
/// eig(A_bar - L_bar C_bar) against the requested s_i, r = 0..4. With the
/// `Continuous` discretization, the emulated observer's eigenvalues are exp(s_i T_s)
/// exactly, wherever the sampled-data check lets the design through.
#[test]
fn continuous_placement_on_shipped_sets_r0_to_r4() {
    let mut failures = Vec::new();
    for case in CASES {
        let mut worst: f64 = 0.0;
        let mut per_r = Vec::new();
        let mut emulated = Vec::new();
        for r in 0..=4 {
            let poles = (case.poles)(dim(case.cfg, r));
            let plant = Config::from_toml_str(case.cfg)
                .unwrap()
                .plant_model()
                .unwrap();
            let aug = observer::augment(&plant, r);
            let err = match observer::place_observer(&aug.a, &aug.c, &poles) {
                Ok(l_bar) => {
                    let achieved = linalg::eigenvalues(&(&aug.a - &l_bar * &aug.c));
                    if case.coincident {
                        checks::pole_error(&achieved, &poles)
                    } else {
                        individual_error(&achieved, &poles)
                    }
                }
                Err(e) => {
                    failures.push(format!("{} r = {r}: placement refused {e:?}", case.name));
                    f64::NAN
                }
            };
            if err.is_nan() || err > TOL {
                failures.push(format!(
                    "{} r = {r}: continuous pole error {err:.3e} > 1e-6",
                    case.name
                ));
            }
            per_r.push(format!("{err:.1e}"));
            worst = worst.max(err);
            // the design's own continuous twin is the same computation
            if let Ok(d) =
                design::design(&spec(case.cfg, r, poles.clone(), Discretization::Discrete))
            {
                let e2 = continuous_error(&d, &poles, case.coincident);
                assert_eq!(e2.to_bits(), err.to_bits());
                if err <= TOL {
                    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
                }
            }

            let s = spec(case.cfg, r, poles.clone(), Discretization::Continuous);
            match design::design(&s) {
                Ok(d) => {
                    let zs = discrete(&poles, s.sample_period);
                    let achieved = linalg::eigenvalues(&d.f);
                    let e = if case.coincident {
                        checks::pole_error(&achieved, &zs)
                    } else {
                        individual_error(&achieved, &zs)
                    };
                    if e.is_nan() || e > TOL {
                        failures.push(format!("{} r = {r}: emulated {e:.3e}", case.name));
                    }
                    // F is the exact exponential of the continuous error dynamics
                    let pp = d.paper.as_ref().unwrap();
                    let a_o = &d.augmented.a - &pp.l_bar * &d.augmented.c;
                    let f_ref = linalg::expm(&(a_o * s.sample_period));
                    assert!((&f_ref - &d.f).norm() <= 1e-12 * f_ref.norm().max(1.0));
                    emulated.push(format!("r{r}:{e:.1e}"));
                }
                Err(DesignError::SampledDataUnstable { spectral_radius }) => {
                    emulated.push(format!("r{r}:unstable({spectral_radius:.3})"));
                }
                Err(e) => emulated.push(format!("r{r}:{e}")),
            }
        }
        println!(
            "continuous {:<42} worst {worst:.2e}  per r: {}  emulated: {}",
            case.name,
            per_r.join(" "),
            emulated.join(" ")
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

// ---------------------------------------------------------------- closed forms

fn double_integrator_spec(r: usize, poles: Vec<C64>, ts: f64, disc: Discretization) -> DesignSpec {
    // x'' = b u, y = x: companion(&[0, 0], b); reference (s + 2)(s + 3)
    let b = 4.0;
    let plant = companion(&[0.0, 0.0], b);
    let a_m = companion(&[6.0, 5.0], 1.0).a;
    let b_m = Mat::from_column_slice(2, 1, &[0.0, 6.0]);
    DesignSpec {
        plant,
        a_m,
        b_m,
        k: vec![3.0],
        sample_period: ts,
        filter_order: r,
        observer: ObserverSpec::Poles {
            poles,
            discretization: disc,
        },
        u_min: vec![-1e9],
        u_max: vec![1e9],
        x_hat_0: vec![0.0, 0.0],
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1e-300)
}

/// Double integrator `x'' = b u`, `y = x`: the observer gains in closed form.
///
/// - continuous, r = 0: `det(sI - A + L C) = s^2 + l1 s + l2`, so
///   `L = [-(s1 + s2), s1 s2]`;
/// - continuous, r = 1: `A_bar` is a chain with gain b, `det = s^3 + l1 s^2 + l2 s + b l3`,
///   so `L_bar = [-(s1+s2+s3), s1 s2 + s1 s3 + s2 s3, -s1 s2 s3 / b]` and the paper's
///   `tau = B^+ L / L_bar[e] = -(s1 s2 + s1 s3 + s2 s3) / (s1 s2 s3)`;
/// - discrete, r = 0: `Phi = [[1, T], [0, 1]]`, `det(zI - Phi + L C) =
///   z^2 - (2 - l1) z + 1 - l1 + T l2`, so `L_d = [2 - z1 - z2, (1 - z1)(1 - z2) / T]`.
#[test]
fn double_integrator_gains_in_closed_form() {
    let b = 4.0;
    let ts = 0.01;
    for (s1, s2) in [(-3.0, -7.0), (-20.0, -20.0)] {
        let d = design::design(&double_integrator_spec(
            0,
            vec![re(s1), re(s2)],
            ts,
            Discretization::Discrete,
        ))
        .unwrap();
        let l = &d.paper.as_ref().unwrap().l_bar;
        assert!(close(l[0], -(s1 + s2), 1e-12), "{l}");
        assert!(close(l[1], s1 * s2, 1e-12), "{l}");
        let (z1, z2) = ((s1 * ts).exp(), (s2 * ts).exp());
        let ld = d.l_discrete.as_ref().unwrap();
        assert!(close(ld[0], 2.0 - z1 - z2, 1e-12), "{ld}");
        assert!(close(ld[1], (1.0 - z1) * (1.0 - z2) / ts, 1e-10), "{ld}");
        assert!((&d.g_y - ld).norm() == 0.0 && (&d.g_u - &d.gamma).norm() == 0.0);
    }
    // complex pair, continuous r = 0: s^2 + 2 s + 5 -> L = [2, 5]
    let d = design::design(&double_integrator_spec(
        0,
        vec![Complex::new(-1.0, 2.0), Complex::new(-1.0, -2.0)],
        ts,
        Discretization::Discrete,
    ))
    .unwrap();
    let l = &d.paper.as_ref().unwrap().l_bar;
    assert!(close(l[0], 2.0, 1e-12) && close(l[1], 5.0, 1e-12), "{l}");

    for [s1, s2, s3] in [[-5.0, -8.0, -13.0], [-10.0, -10.0, -10.0]] {
        let d = design::design(&double_integrator_spec(
            1,
            vec![re(s1), re(s2), re(s3)],
            ts,
            Discretization::Discrete,
        ))
        .unwrap();
        let pp = d.paper.as_ref().unwrap();
        let pairs = s1 * s2 + s1 * s3 + s2 * s3;
        let prod = s1 * s2 * s3;
        let l = &pp.l_bar;
        assert!(close(l[0], -(s1 + s2 + s3), 1e-12), "{l}");
        assert!(close(l[1], pairs, 1e-12), "{l}");
        assert!(close(l[2], -prod / b, 1e-12), "{l}");
        let tau = pp.tau.as_ref().unwrap();
        assert_eq!(tau.len(), 1);
        assert!(close(tau[0], -pairs / prod, 1e-12), "{tau:?}");
        assert!(close(pp.l[1], pairs, 1e-12));
    }
}

/// Discrete r = 1 on the double integrator against an independently assembled
/// `Phi_bar` (closed form of the ZOH of a gain-b chain) and its characteristic
/// polynomial: `det(zI - Phi_bar + L_d C_bar)` evaluated at each requested `z_i` vanishes.
#[test]
fn double_integrator_r1_discrete_against_closed_form_phi() {
    let b = 4.0;
    let ts = 0.02;
    let poles = vec![re(-15.0), re(-25.0), re(-40.0)];
    let d = design::design(&double_integrator_spec(
        1,
        poles.clone(),
        ts,
        Discretization::Discrete,
    ))
    .unwrap();
    let phi = Mat::from_row_slice(
        3,
        3,
        &[1.0, ts, b * ts * ts / 2.0, 0.0, 1.0, b * ts, 0.0, 0.0, 1.0],
    );
    assert!((&phi - &d.phi).norm() <= 1e-14, "{}", d.phi);
    let gamma = Mat::from_column_slice(3, 1, &[b * ts * ts / 2.0, b * ts, 0.0]);
    assert!((&gamma - &d.gamma).norm() <= 1e-14, "{}", d.gamma);
    let ld = d.l_discrete.as_ref().unwrap();
    let f = &phi - ld * Mat::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    for z in discrete(&poles, ts) {
        let m = DMatrix::<C64>::from_fn(3, 3, |i, j| {
            (if i == j { z } else { re(0.0) }) - re(f[(i, j)])
        });
        let det = m.determinant().norm();
        // relative to the size of the terms of det: (|z| + ||F||)^3
        assert!(
            det <= 1e-12 * (z.norm() + f.norm()).powi(3),
            "z = {z}: {det:e}"
        );
    }
}

/// The paper's structure (eq. 42 for r = 1, eq. 68 for r = 2): the gain built by hand
/// from `(L, tau)` is `[L; tau_r/tau_1 B^+ L; ...; 1/tau_1 B^+ L]`; its eigenvalues,
/// fed to the placement, give that same gain back (single-output placement is unique),
/// on both shipped plants; and the design from the paper's parameters emulates exactly
/// `exp((A_bar - L_bar C_bar) T_s)`.
#[test]
fn paper_structure_eq42_eq68_against_placement() {
    for cfg in [QUANSER, TABLE1] {
        let plant = Config::from_toml_str(cfg).unwrap().plant_model().unwrap();
        let b = plant.b[(3, 0)];
        // a design to take realistic (L, tau) from (one the emulation keeps stable)
        for r in [1usize, 2] {
            let poles = if cfg == QUANSER {
                distinct_real(40.0, 4 + r)
            } else {
                let mut v = vec![re(fast_pole(TABLE1))];
                v.extend(distinct_real(50.0, 3 + r));
                v
            };
            let d = design::design(&spec(cfg, r, poles, Discretization::Discrete)).unwrap();
            let pp = d.paper.as_ref().unwrap();
            let tau = pp.tau.clone().unwrap();
            assert!(tau.iter().all(|t| *t > 0.0), "{tau:?}");
            let l: Vec<f64> = pp.l.iter().copied().collect();
            // by hand: B = [0, 0, 0, b]^T, B^+ L = l_4 / b
            let bpl = l[3] / b;
            let mut lbar = l.clone();
            if r == 1 {
                lbar.push(bpl / tau[0]); // eq. 42
            } else {
                lbar.push(tau[1] / tau[0] * bpl); // eq. 68, e_1 row: tau_2 / tau_1
                lbar.push(bpl / tau[0]); // e_2 row: 1 / tau_1
            }
            let lbar = Mat::from_column_slice(4 + r, 1, &lbar);
            assert!(
                (&lbar - &pp.l_bar).norm() <= 1e-12 * pp.l_bar.norm(),
                "r = {r}: {lbar} vs {}",
                pp.l_bar
            );
            let again = observer::paper_gain(&plant, &pp.l, &tau);
            assert!((&again - &pp.l_bar).norm() <= 1e-14 * pp.l_bar.norm());
            // uniqueness: place at the eigenvalues of the hand-built gain
            let aug = observer::augment(&plant, r);
            let s = linalg::eigenvalues(&(&aug.a - &lbar * &aug.c));
            let placed = observer::place_observer(&aug.a, &aug.c, &s).unwrap();
            let rel = (&placed - &lbar)
                .component_mul(&lbar.map(|v| 1.0 / v))
                .amax();
            assert!(
                rel <= 1e-6,
                "r = {r}: re-placed gain differs by {rel:.3e} (entrywise)"
            );
            // the design from the paper's parameters
            let mut sp = spec(cfg, r, vec![], Discretization::Continuous);
            sp.observer = ObserverSpec::Paper {
                l: l.clone(),
                tau: tau.clone(),
            };
            let dp = design::design(&sp).unwrap();
            let ts = sp.sample_period;
            let f_ref = linalg::expm(&((&aug.a - &lbar * &aug.c) * ts));
            assert!((&dp.f - &f_ref).norm() <= 1e-12 * f_ref.norm());
            assert!(dp.requested_poles.is_empty() && dp.pole_error == 0.0);
            assert!(dp.l_discrete.is_none());
            println!(
                "paper structure {} r = {r}: tau = {tau:?}, re-placement entrywise {rel:.2e}",
                if cfg == QUANSER { "2dsfj" } else { "table1" }
            );
        }
    }
}

/// Eight distinct real poles `-1000 (1 + 0.15 i)` for the stiff set with r = 4 are
/// beyond double precision: the placed `F` has eigenvalue condition numbers up to
/// ~2e8 (balanced basis), so rounding `F`'s entries by one ulp alone moves an
/// eigenvalue by more than 1e-6 relative. The placement is as good as that (backward
/// stable), and the design refuses the request, naming the achieved error, rather
/// than accept it. r = 0..3 of the same family are accepted (worst 1.7e-8).
#[test]
fn ill_conditioned_request_is_refused_with_its_number() {
    let r = 4;
    let poles = distinct_real(1000.0, 8);
    let s = spec(TABLE1, r, poles.clone(), Discretization::Discrete);
    let err = design::design(&s).unwrap_err();
    let DesignError::PolesNotAchieved { relative_error } = err else {
        panic!("{err}");
    };
    assert!(
        relative_error > 1e-6 && relative_error < 1e-5,
        "{relative_error:e}"
    );
    assert_eq!(
        err.to_string(),
        format!(
            "requested observer poles not achieved: relative error {relative_error:.3e} exceeds 1e-6"
        )
    );
    // the same placement, by hand, and what one ulp of rounding in F does
    let aug = observer::augment(&s.plant, r);
    let (phi, _) = linalg::c2d_zoh(&aug.a, &aug.b, s.sample_period);
    let zs = discrete(&poles, s.sample_period);
    let l = observer::place_observer(&phi, &aug.c, &zs).unwrap();
    let f = &phi - &l * &aug.c;
    let placed = individual_error(&linalg::eigenvalues(&f), &zs);
    assert!((placed - relative_error).abs() <= 1e-3 * relative_error);
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut moved: f64 = 0.0;
    for _ in 0..20 {
        let fp = f.map(|v| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            v * (1.0 + f64::EPSILON * u)
        });
        let e = linalg::eigenvalues(&fp);
        let ach = linalg::eigenvalues(&f);
        moved = moved.max(individual_error(&e, &ach));
    }
    println!(
        "table1 r = 4, -1000 (1 + 0.15 i): placed {placed:.2e}, one-ulp perturbation of F moves eigenvalues by up to {moved:.2e}"
    );
    assert!(
        moved > 0.1 * placed,
        "one ulp in F moves the eigenvalues by only {moved:.2e}, the placement is off by {placed:.2e}"
    );
}
