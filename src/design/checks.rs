//! Design checks that need more than one line: invariant zeros (Assumption 2(iii)),
//! achieved-versus-requested poles, and the stability certificate of Section 6.

use nalgebra::{Complex, DMatrix};

use super::linalg::{self, Mat};
use super::model::StateSpace;

/// Relative variation of `det [[lambda I - A, -B], [W C, 0]]` over a circle in the
/// complex plane (W squares a tall system down to m outputs).
///
/// For a square system the determinant is a polynomial in `lambda` of degree at
/// most `n`; it is a non-zero constant exactly when there are no invariant zeros.
/// Sampling it at `n + 1` points of a circle of radius `rho` (well above the
/// system's own frequencies) and measuring how much it varies decides that, with
/// zeros beyond about `1e6 rho` being indistinguishable from zeros at infinity
/// (`rho` is the smaller of `10 ||A||` and `10 max(spectral radius, 1e-3 ||A||)`,
/// in the balanced basis).
/// Returns `f64::INFINITY` when the determinant vanishes (degenerate system).
/// Evaluated in the balanced basis of `A` (the determinant is basis invariant).
pub fn invariant_zero_variation(plant: &StateSpace) -> f64 {
    let (n, m, p) = (plant.n(), plant.m(), plant.p());
    let (d, ab) = linalg::balance(&plant.a);
    let bb = Mat::from_fn(n, m, |i, j| plant.b[(i, j)] / d[i]);
    let cb = Mat::from_fn(p, n, |i, j| plant.c[(i, j)] * d[j]);
    // square down: W = first m rows of an orthonormal mixing (deterministic)
    let w = Mat::from_fn(m, p, |i, j| {
        if p == m {
            if i == j { 1.0 } else { 0.0 }
        } else {
            ((i + 1) as f64 * 0.7 + (j + 1) as f64 * 1.3).cos()
        }
    });
    let wc = &w * &cb;
    // Two radii: 10 ||A|| (above every frequency of the system) and, when it is
    // smaller, 10 x the spectral radius. For a non-normal A (a phase-variable model
    // moved to another basis) ||A|| can exceed the spectral radius by orders of
    // magnitude, and the determinant, of size ~ rho^-(relative degree) after the
    // row scaling, is then lost in rounding (a spurious variation of 1e-3..1e-1 was
    // measured). Rounding can only add variation and a real zero z shows at any
    // radius above ~1e-6 |z|, so the smaller of the two variations decides.
    let rho_norm = 10.0 * ab.norm().max(1.0);
    let rho_spec = 10.0
        * linalg::spectral_radius(&ab)
            .max(1e-3 * ab.norm())
            .max(1e-12);
    let mut best = variation_at(&ab, &bb, &wc, rho_norm);
    if rho_spec < rho_norm {
        best = best.min(variation_at(&ab, &bb, &wc, rho_spec));
    }
    best
}

/// The relative variation of the scaled system-matrix determinant over the circle
/// of radius `rho` (`n + 1` samples).
fn variation_at(ab: &Mat, bb: &Mat, wc: &Mat, rho: f64) -> f64 {
    let (n, m) = (ab.nrows(), bb.ncols());
    let samples = n + 1;
    let mut dets = Vec::with_capacity(samples);
    for k in 0..samples {
        let theta = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / samples as f64;
        let lambda = Complex::from_polar(rho, theta);
        let dim = n + m;
        let mut s = DMatrix::<Complex<f64>>::zeros(dim, dim);
        for i in 0..n {
            for j in 0..n {
                s[(i, j)] = Complex::new(-ab[(i, j)], 0.0);
            }
            s[(i, i)] += lambda;
            for j in 0..m {
                s[(i, n + j)] = Complex::new(-bb[(i, j)], 0.0);
            }
        }
        for i in 0..m {
            for j in 0..n {
                s[(n + i, j)] = Complex::new(wc[(i, j)], 0.0);
            }
        }
        // scale the rows of lambda I - A by 1/rho so the determinant stays O(1)
        for i in 0..n {
            for j in 0..dim {
                s[(i, j)] /= rho;
            }
        }
        dets.push(s.lu().determinant());
    }
    let mean = dets.iter().sum::<Complex<f64>>() / samples as f64;
    let largest = dets.iter().map(|z| z.norm()).fold(0.0, f64::max);
    if mean.norm() <= 1e-300 || largest == 0.0 {
        return f64::INFINITY;
    }
    dets.iter().map(|z| (z - mean).norm()).fold(0.0, f64::max) / mean.norm()
}

/// Compare achieved eigenvalues with requested poles, aware of multiplicity.
///
/// Requested poles closer than 1e-9 (relative) form a cluster of multiplicity
/// `k`; the `k` achieved eigenvalues nearest to it are assigned to it. A
/// non-derogatory eigenvalue of multiplicity `k` is perturbed by `O(eps^(1/k))`
/// by rounding alone, so the individual eigenvalues of a cluster cannot be
/// compared tightly; the cluster *centre* (mean) can, and it is what this returns:
/// the worst relative error of a cluster centre, or infinity when an individual
/// eigenvalue of a multiple cluster (`k > 1`) lies outside `10 (1e-14)^(1/k)`
/// (relative) of it. For a simple pole the centre is the eigenvalue, so its own
/// relative error is what enters.
pub fn pole_error(achieved: &[Complex<f64>], requested: &[Complex<f64>]) -> f64 {
    if achieved.len() != requested.len() {
        return f64::INFINITY;
    }
    let mut clusters: Vec<(Complex<f64>, usize)> = Vec::new();
    for p in requested {
        match clusters
            .iter_mut()
            .find(|(c, _)| (c - p).norm() <= 1e-9 * p.norm().max(1e-300))
        {
            Some(c) => c.1 += 1,
            None => clusters.push((*p, 1)),
        }
    }
    let mut free: Vec<Complex<f64>> = achieved.to_vec();
    let mut worst: f64 = 0.0;
    for (centre, k) in clusters {
        free.sort_by(|a, b| (a - centre).norm().total_cmp(&(b - centre).norm()));
        let taken: Vec<_> = free.drain(..k).collect();
        let scale = centre.norm().max(1e-300);
        let mean = taken.iter().sum::<Complex<f64>>() / k as f64;
        // A simple pole's "cluster centre" is the eigenvalue itself: its error is
        // returned as it is (an infinity here would hide the number from the report).
        let spread_tol = 10.0 * (1e-14f64).powf(1.0 / k as f64);
        if k > 1
            && taken
                .iter()
                .any(|z| (z - centre).norm() / scale > spread_tol.max(1e-6))
        {
            return f64::INFINITY;
        }
        worst = worst.max((mean - centre).norm() / scale);
    }
    worst
}

/// The stability certificate of Section 6 for one set of error dynamics.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// `||P||` (2-norm) of the Lyapunov solution.
    pub p_norm: f64,
    /// `lambda_min(Q)` (Q = I here, so 1).
    pub lambda_min_q: f64,
    /// Radius of the ball outside which `V = w^T P w` decreases, per unit `mu`
    /// (continuous: eq. 63's `2 ||P|| / lambda_1`).
    pub radius_per_mu: f64,
    /// Discrete only: the tight peak bound `sum_k ||F^k G_e||` of the error for
    /// `|e^(r)| <= mu` (the l1 norm of the error's impulse response), per unit `mu`;
    /// basis-dependent like the Lyapunov radius, but not conservative.
    pub peak_per_mu: Option<f64>,
}

/// Continuous certificate (eq. 58-63): `P A_o + A_o^T P = -Q`, radius `2 ||P|| ||E|| / lambda_1`.
pub fn continuous_certificate(a_o: &Mat, e: &Mat) -> Option<Certificate> {
    let n = a_o.nrows();
    let p = linalg::clyap(a_o, &Mat::identity(n, n))?;
    let p_norm = linalg::norm2(&p);
    Some(Certificate {
        p_norm,
        lambda_min_q: 1.0,
        radius_per_mu: 2.0 * p_norm * linalg::norm2(e),
        peak_per_mu: None,
    })
}

/// Discrete analogue: error `w_{k+1} = F w_k + G_e d_k` with `|d_k| <= mu`, where
/// `G_e = int_0^T e^(A_bar s) ds E` carries `e^(r)` over one sample period.
/// With `F^T P F - P = -Q`, `V` decreases outside
/// `||w|| = mu ||G_e|| (a + sqrt(a^2 + lambda_1 ||P||)) / lambda_1`, `a = ||F^T P||`.
/// (`e^(r)` is taken as constant over a sample period, as the augmented ZOH model does.)
pub fn discrete_certificate(f: &Mat, g_e: &Mat) -> Option<Certificate> {
    let n = f.nrows();
    let p = linalg::dlyap(f, &Mat::identity(n, n))?;
    let p_norm = linalg::norm2(&p);
    let a = linalg::norm2(&(f.transpose() * &p));
    let lambda1 = 1.0;
    let radius = linalg::norm2(g_e) * (a + (a * a + lambda1 * p_norm).sqrt()) / lambda1;
    Some(Certificate {
        p_norm,
        lambda_min_q: lambda1,
        radius_per_mu: radius,
        peak_per_mu: peak_bound(f, g_e),
    })
}

/// `sum_k ||F^k G||` until the terms are negligible (`None` if `F` is not stable enough
/// for the sum to converge within a million terms).
fn peak_bound(f: &Mat, g: &Mat) -> Option<f64> {
    let mut v = g.clone();
    let mut sum = 0.0;
    for _ in 0..1_000_000 {
        let term = linalg::norm2(&v);
        sum += term;
        if term <= 1e-13 * sum || term == 0.0 {
            return Some(sum);
        }
        v = f * v;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::model::companion;

    #[test]
    fn peak_bound_of_a_scalar_is_the_geometric_series() {
        let f = Mat::from_element(1, 1, 0.9);
        let g = Mat::from_element(1, 1, 0.5);
        let c = discrete_certificate(&f, &g).unwrap();
        assert!((c.peak_per_mu.unwrap() - 5.0).abs() < 1e-10, "{c:?}");
        // V = p w^2 with p = 1 / (1 - 0.81)
        assert!((c.p_norm - 1.0 / 0.19).abs() < 1e-10);
        assert!(c.radius_per_mu >= c.peak_per_mu.unwrap());
    }

    #[test]
    fn no_zeros_for_all_pole_transfer_function() {
        let ss = companion(&[0.0, 2801.0, 201.8, 70.9], 5470.0);
        assert!(invariant_zero_variation(&ss) < 1e-9);
    }

    #[test]
    fn detects_a_zero() {
        // (s + 2) / (s^2 + 3 s + 5): companion with C = [2, 1]
        let mut ss = companion(&[5.0, 3.0], 1.0);
        ss.c[(0, 1)] = 1.0;
        ss.c[(0, 0)] = 2.0;
        assert!(invariant_zero_variation(&ss) > 1e-3);
    }

    #[test]
    fn pole_error_clusters() {
        let c = |r| Complex::new(r, 0.0);
        let req = [c(-1.0), c(-1.0), c(-2.0)];
        let ach = [c(-1.0 + 1e-8), c(-1.0 - 1e-8), c(-2.0 + 2e-9)];
        let e = pole_error(&ach, &req);
        assert!(e < 1e-8, "{e}");
        let ach = [c(-1.1), c(-1.0), c(-2.0)];
        assert!(pole_error(&ach, &req) > 1e-3);
    }
}
