//! Numerical building blocks of the design: balancing, exact zero-order-hold
//! discretization, single-output pole placement in a well-conditioned basis,
//! the discrete Riccati equation, Lyapunov equations, rank tests.
//!
//! Everything here works on [`nalgebra::DMatrix`] and runs once, at design time.
//! The phase-variable models this crate is built for are badly scaled (entries
//! spanning 1e0..1e10 for the stiff Table 1 set), so every routine that makes a
//! numerical rank or eigenvalue decision first moves to a balanced basis.

use nalgebra::{Complex, DMatrix, DVector};

/// Dense real matrix used throughout the design.
pub type Mat = DMatrix<f64>;

/// Parlett-Reinsch balancing with powers of two (exact in floating point).
///
/// Returns `(D, D^-1 A D)` with `D` diagonal, stored as the vector of its diagonal.
pub fn balance(a: &Mat) -> (DVector<f64>, Mat) {
    let n = a.nrows();
    let mut m = a.clone();
    let mut d = DVector::from_element(n, 1.0);
    let radix = 2.0_f64;
    for _sweep in 0..200 {
        let mut done = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            // (an infinite c or r never scales to within a factor 2 of the other:
            // the loops below would not end)
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / radix;
            while c < g {
                f *= radix;
                c *= radix * radix;
            }
            g = r * radix;
            while c > g {
                f /= radix;
                c /= radix * radix;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
                d[i] *= f;
            }
        }
        if done {
            break;
        }
    }
    (d, m)
}

/// `D^-1 A D` for a diagonal `D` given by its diagonal.
pub fn similarity_diag(a: &Mat, d: &DVector<f64>) -> Mat {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] * d[j] / d[i])
}

/// Matrix exponential computed in a balanced basis (`e^A = D e^(D^-1 A D) D^-1`);
/// NaN for a matrix with a non-finite entry or a norm above 1e30, whose exponential
/// is of no use in a design: nalgebra's `exp` squares `ceil(log2(eta))` times, `eta`
/// from norms of powers up to `M^10`, and for an infinite `eta` that is 2^64 times (a
/// hang found by fuzzing, docs/fuzzing.md). Balancing a matrix with subnormal entries
/// can scale others that far: then the unbalanced matrix is used.
pub fn expm(a: &Mat) -> Mat {
    let moderate = |m: &Mat| m.iter().all(|x| x.is_finite()) && m.norm() <= 1e30;
    if !moderate(a) {
        return Mat::from_element(a.nrows(), a.ncols(), f64::NAN);
    }
    let (d, ab) = balance(a);
    let (d, ab) = if moderate(&ab) && d.iter().all(|x| x.is_finite() && *x > 0.0) {
        (d, ab)
    } else {
        (DVector::from_element(a.nrows(), 1.0), a.clone())
    };
    let e = ab.exp();
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| e[(i, j)] * d[i] / d[j])
}

/// Exact zero-order-hold discretization of `x' = A x + B u` with period `ts`:
/// `Phi = e^(A ts)`, `Gamma = int_0^ts e^(A s) ds B`, from the exponential of the
/// block matrix `[[A, B], [0, 0]] ts`.
pub fn c2d_zoh(a: &Mat, b: &Mat, ts: f64) -> (Mat, Mat) {
    let n = a.nrows();
    let m = b.ncols();
    let mut blk = Mat::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    let e = expm(&blk);
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

/// Iteration limit of the Schur and SVD iterations for an `n x n` problem (LAPACK
/// allows 30 per eigenvalue; this is more generous). nalgebra's default is no limit:
/// a matrix with non-finite or overflowing entries then never converges (a hang of
/// the design found by fuzzing, docs/fuzzing.md).
fn max_iterations(n: usize) -> usize {
    100 * n.max(10)
}

/// Eigenvalues of a real square matrix, computed in a balanced basis; all NaN when the
/// Schur iteration does not converge (non-finite or overflowing entries).
pub fn eigenvalues(a: &Mat) -> Vec<Complex<f64>> {
    let (_, ab) = balance(a);
    let n = ab.nrows();
    // nalgebra's `complex_eigenvalues` with its own tolerance, but bounded
    match nalgebra::Schur::try_new(ab, f64::EPSILON, max_iterations(n)) {
        Some(s) => s.complex_eigenvalues().iter().copied().collect(),
        None => vec![Complex::new(f64::NAN, f64::NAN); n],
    }
}

/// Largest eigenvalue modulus; NaN when the eigenvalues are (never a radius that
/// passes a `rho < 1` check).
pub fn spectral_radius(a: &Mat) -> f64 {
    eigenvalues(a)
        .iter()
        .map(|z| z.norm())
        .fold(0.0, max_or_nan)
}

/// `max` that keeps a NaN (`f64::max` drops it).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// nalgebra's `svd` (same tolerance, sorted), bounded; `None` when it does not converge
/// or gives a NaN.
fn svd(a: Mat, compute_u: bool) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    let n = a.nrows().max(a.ncols());
    let mut s = a.try_svd_unordered(compute_u, false, 5.0 * f64::EPSILON, max_iterations(n))?;
    // (nalgebra's sort panics on a NaN singular value)
    if s.singular_values.iter().any(|x| x.is_nan()) {
        return None;
    }
    s.sort_by_singular_values();
    Some(s)
}

/// Householder vector `v` (with `v[0] = 1`) and `beta` such that
/// `(I - beta v v^T) x = alpha e_1`. Returns `(v, beta, alpha)`.
fn householder(x: &DVector<f64>) -> (DVector<f64>, f64, f64) {
    let norm = x.norm();
    let mut v = x.clone();
    if norm == 0.0 {
        return (v, 0.0, 0.0);
    }
    let alpha = if x[0] >= 0.0 { -norm } else { norm };
    v[0] -= alpha;
    let vnorm2 = v.norm_squared();
    if vnorm2 == 0.0 {
        return (v, 0.0, alpha);
    }
    (v, 2.0 / vnorm2, alpha)
}

/// Apply `H = I - beta v v^T` acting on indices `k..` from the left and right: `H A H`.
fn apply_householder_both(a: &mut Mat, q: &mut Mat, v: &DVector<f64>, beta: f64, k: usize) {
    if beta == 0.0 {
        return;
    }
    let n = a.nrows();
    let len = n - k;
    // left: rows k.. of A
    for j in 0..n {
        let mut s = 0.0;
        for i in 0..len {
            s += v[i] * a[(k + i, j)];
        }
        s *= beta;
        for i in 0..len {
            a[(k + i, j)] -= s * v[i];
        }
    }
    // right: columns k.. of A, and of Q
    for mat in [a, q] {
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..len {
                s += mat[(i, k + j)] * v[j];
            }
            s *= beta;
            for j in 0..len {
                mat[(i, k + j)] -= s * v[j];
            }
        }
    }
}

/// Controller-Hessenberg form of a single-input pair: orthogonal `Q` with
/// `Q^T b = beta e_1` and `H = Q^T A Q` upper Hessenberg. Returns `(H, Q, beta)`.
pub fn controller_hessenberg(a: &Mat, b: &DVector<f64>) -> (Mat, Mat, f64) {
    let n = a.nrows();
    let mut h = a.clone();
    let mut q = Mat::identity(n, n);
    let (v, beta_h, alpha) = householder(b);
    apply_householder_both(&mut h, &mut q, &v, beta_h, 0);
    for k in 0..n.saturating_sub(2) {
        let x = DVector::from_iterator(n - k - 1, (k + 1..n).map(|i| h[(i, k)]));
        let (v, beta_h, _) = householder(&x);
        apply_householder_both(&mut h, &mut q, &v, beta_h, k + 1);
        for i in k + 2..n {
            h[(i, k)] = 0.0;
        }
    }
    (h, q, alpha)
}

/// Why a pole placement could not be done.
#[derive(Debug, Clone, PartialEq)]
pub enum PlacementError {
    /// The pair is not controllable (dual: not observable); `rank` is the size of the
    /// controllable part found before a negligible subdiagonal.
    Uncontrollable {
        /// Dimension of the controllable subspace found.
        rank: usize,
        /// Dimension of the state.
        n: usize,
    },
    /// The requested pole set is not closed under complex conjugation, or has the wrong size.
    BadPoles(String),
}

/// Single-input pole placement: the row `k` with `eig(A - b k) = poles`.
///
/// Numerically: balance `A`, reduce `(A, b)` to controller-Hessenberg form by
/// orthogonal transformations, where Ackermann's formula reduces to
/// `k_H = e_n^T p(H) / (beta prod h_{i+1,i})` (the controllability matrix is
/// triangular there), evaluated as a product of row vectors with the
/// subdiagonal scaling interleaved; then transform back. Repeated poles are fine.
pub fn place_single_input(
    a: &Mat,
    b: &DVector<f64>,
    poles: &[Complex<f64>],
) -> Result<DVector<f64>, PlacementError> {
    let n = a.nrows();
    if poles.len() != n {
        return Err(PlacementError::BadPoles(format!(
            "{} poles requested for a state of dimension {n}",
            poles.len()
        )));
    }
    let pairs = pair_poles(poles)?;
    let (d, ab) = balance(a);
    // b in the balanced basis: x = D x~, so b~ = D^-1 b
    let bb = DVector::from_fn(n, |i, _| b[i] / d[i]);
    let (h, q, beta) = controller_hessenberg(&ab, &bb);
    let scale = h.norm().max(beta.abs()).max(f64::MIN_POSITIVE);
    if beta.abs() <= 1e-13 * scale {
        return Err(PlacementError::Uncontrollable { rank: 0, n });
    }
    for i in 0..n.saturating_sub(1) {
        if h[(i + 1, i)].abs() <= 1e-11 * scale {
            return Err(PlacementError::Uncontrollable { rank: i + 1, n });
        }
    }
    // x = e_n^T p(H) / prod subdiagonals, one factor at a time
    let mut x = DVector::zeros(n);
    x[n - 1] = 1.0;
    let mut sub = n - 1; // next subdiagonal index to divide by (h[sub, sub-1])
    let row_times = |x: &DVector<f64>| -> DVector<f64> {
        DVector::from_fn(n, |j, _| (0..n).map(|i| x[i] * h[(i, j)]).sum())
    };
    for factor in &pairs {
        match *factor {
            PoleFactor::Real(l) => {
                let xh = row_times(&x);
                x = xh - &x * l;
                if sub > 0 {
                    x /= h[(sub, sub - 1)];
                    sub -= 1;
                }
            }
            PoleFactor::Pair(re, abs2) => {
                let xh = row_times(&x);
                let xhh = row_times(&xh);
                x = xhh - &xh * (2.0 * re) + &x * abs2;
                for _ in 0..2 {
                    if sub > 0 {
                        x /= h[(sub, sub - 1)];
                        sub -= 1;
                    }
                }
            }
        }
    }
    let k_h = x / beta;
    // k_H^T = k~^T Q  =>  k~ = Q k_H ; back to the original basis: k = k~ D^-1
    let k_b = &q * k_h;
    Ok(DVector::from_fn(n, |i, _| k_b[i] / d[i]))
}

/// A real factor of the desired characteristic polynomial.
enum PoleFactor {
    /// `(s - l)`
    Real(f64),
    /// `(s^2 - 2 re s + abs2)`
    Pair(f64, f64),
}

fn pair_poles(poles: &[Complex<f64>]) -> Result<Vec<PoleFactor>, PlacementError> {
    let mut used = vec![false; poles.len()];
    let mut out = Vec::new();
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let p = poles[i];
        if !p.re.is_finite() || !p.im.is_finite() {
            return Err(PlacementError::BadPoles(format!("pole {p} is not finite")));
        }
        let tol = 1e-12 * p.norm().max(1.0);
        if p.im.abs() <= tol {
            out.push(PoleFactor::Real(p.re));
            continue;
        }
        let partner = (0..poles.len())
            .find(|&j| !used[j] && (poles[j] - p.conj()).norm() <= 1e-9 * p.norm().max(1.0));
        match partner {
            Some(j) => {
                used[j] = true;
                out.push(PoleFactor::Pair(p.re, p.norm_sqr()));
            }
            None => {
                return Err(PlacementError::BadPoles(format!(
                    "pole {p} has no complex-conjugate partner"
                )));
            }
        }
    }
    Ok(out)
}

/// Dimension of the controllable subspace of `(A, B)`, by an orthonormal
/// block-Krylov (staircase) iteration with SVD rank decisions, in a balanced basis.
pub fn controllable_dimension(a: &Mat, b: &Mat) -> usize {
    let n = a.nrows();
    let (d, ab) = balance(a);
    let bb = Mat::from_fn(n, b.ncols(), |i, j| b[(i, j)] / d[i]);
    let scale = ab.norm().max(bb.norm()).max(f64::MIN_POSITIVE);
    let tol = 1e-10 * scale;
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut frontier = bb.clone();
    loop {
        // remove components along the existing basis (twice, for orthogonality)
        for _ in 0..2 {
            for v in &basis {
                for j in 0..frontier.ncols() {
                    let c = v.dot(&frontier.column(j));
                    let mut col = frontier.column_mut(j);
                    col.axpy(-c, v, 1.0);
                }
            }
        }
        let Some(svd) = svd(frontier.clone(), true) else {
            // no convergence (non-finite entries): nothing is shown controllable
            return basis.len();
        };
        let u = svd.u.expect("U requested");
        let mut added = Vec::new();
        for (k, s) in svd.singular_values.iter().enumerate() {
            if *s > tol && basis.len() + added.len() < n {
                added.push(u.column(k).into_owned());
            }
        }
        if added.is_empty() || basis.len() + added.len() >= n {
            let total = basis.len() + added.len();
            return total.min(n);
        }
        let mut next = Mat::zeros(n, added.len());
        for (k, v) in added.iter().enumerate() {
            next.set_column(k, &(&ab * v));
        }
        basis.extend(added);
        frontier = next;
    }
}

/// Solve the discrete Lyapunov equation `F^T P F - P = -Q` by the Kronecker form.
/// Returns `None` when the linear system is singular (F has reciprocal eigenvalue pairs).
pub fn dlyap(f: &Mat, q: &Mat) -> Option<Mat> {
    let n = f.nrows();
    let ft = f.transpose();
    let k = Mat::identity(n * n, n * n) - ft.kronecker(&ft);
    let rhs = DVector::from_column_slice(q.as_slice());
    let sol = k.lu().solve(&rhs)?;
    let p = Mat::from_column_slice(n, n, sol.as_slice());
    Some((&p + p.transpose()) * 0.5)
}

/// Solve the continuous Lyapunov equation `A^T P + P A = -Q` by the Kronecker form.
pub fn clyap(a: &Mat, q: &Mat) -> Option<Mat> {
    let n = a.nrows();
    let at = a.transpose();
    let i = Mat::identity(n, n);
    let k = i.kronecker(&at) + at.kronecker(&i);
    let rhs = -DVector::from_column_slice(q.as_slice());
    let sol = k.lu().solve(&rhs)?;
    let p = Mat::from_column_slice(n, n, sol.as_slice());
    Some((&p + p.transpose()) * 0.5)
}

/// Stabilizing solution of the discrete algebraic Riccati equation
/// `X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q` by the structure-preserving
/// doubling algorithm (quadratically convergent). Returns `None` if it does not converge.
pub fn dare(a: &Mat, b: &Mat, q: &Mat, r: &Mat) -> Option<Mat> {
    let n = a.nrows();
    let rinv = r.clone().try_inverse()?;
    let mut ak = a.clone();
    let mut gk = b * rinv * b.transpose();
    let mut hk = q.clone();
    let id = Mat::identity(n, n);
    for _ in 0..200 {
        let w = &id + &gk * &hk;
        let wlu = w.lu();
        let w_inv_a = wlu.solve(&ak)?;
        let w_inv_g = wlu.solve(&gk)?;
        let a_next = &ak * &w_inv_a;
        let g_next = &gk + &ak * w_inv_g * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w_inv_a;
        let change = (&h_next - &hk).norm();
        let size = h_next.norm();
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if !size.is_finite() {
            return None;
        }
        if change <= 1e-14 * size {
            // accept only a solution that satisfies the equation
            let s = r + b.transpose() * &hk * b;
            let gain = s.lu().solve(&(b.transpose() * &hk * a))?;
            let residual = a.transpose() * &hk * a - a.transpose() * &hk * b * gain + q - &hk;
            return (residual.norm() <= 1e-8 * size.max(q.norm())).then_some(hk);
        }
    }
    None
}

/// Matrix 2-norm (largest singular value).
///
/// A single column (the certificate's `F^k G_e` of a one-input plant, a million of them
/// for a short sample period) is computed without the SVD, by the arithmetic nalgebra's
/// SVD does for it, so that the result is the same bits (its scaling by the largest
/// modulus, the Householder reflection's `sqrt` of the sum of squares, the scale undone;
/// `tests::the_column_norm_is_the_svd_bit_for_bit`).
pub fn norm2(a: &Mat) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    if a.ncols() == 1 {
        return column_norm2(a);
    }
    norm2_by_svd(a)
}

/// [`norm2`] of a non-empty single column.
fn column_norm2(a: &Mat) -> f64 {
    let amax = a.camax();
    let r = if amax == 0.0 {
        a.norm_squared().sqrt()
    } else {
        a.unscale(amax).norm_squared().sqrt()
    };
    let s = (r * amax).abs();
    max_or_nan(0.0, s)
}

/// [`norm2`] by the SVD, for any shape.
fn norm2_by_svd(a: &Mat) -> f64 {
    match svd(a.clone(), false) {
        Some(s) => s.singular_values.iter().copied().fold(0.0, max_or_nan),
        None => f64::NAN,
    }
}

/// Least-squares solution `X` of `B X = R` through the pseudo-inverse of `B`
/// (full column rank assumed), and the relative residual `||B X - R|| / max(||R||, scale)`.
pub fn lstsq(b: &Mat, r: &Mat, scale: f64) -> Option<(Mat, f64)> {
    let btb = b.transpose() * b;
    let x = btb.lu().solve(&(b.transpose() * r))?;
    let res = (b * &x - r).norm() / r.norm().max(scale).max(f64::MIN_POSITIVE);
    Some((x, res))
}

/// `exp(z)` of a complex number, the map `z = exp(s T_s)` of a continuous pole to a
/// discrete one: `e^re (cos im + i sin im)`, as `num_complex` computes it, but with the
/// pure-Rust `libm` instead of the platform's `exp`, `sin` and `cos`, so that a design
/// gives the same bits on every platform the FMU is built for (glibc, msvcrt.dll and
/// libSystem round some arguments differently).
pub fn exp_complex(z: Complex<f64>) -> Complex<f64> {
    let r = libm::exp(z.re);
    Complex::new(r * libm::cos(z.im), r * libm::sin(z.im))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex<f64> {
        Complex::new(re, im)
    }

    /// Both NaN, or the same bits.
    fn same(a: f64, b: f64) -> bool {
        (a.is_nan() && b.is_nan()) || a.to_bits() == b.to_bits()
    }

    #[test]
    fn the_column_norm_is_the_svd_bit_for_bit() {
        // special values and magnitudes across the range, signs, zeros, lengths 1..=9
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            3.0,
            1e-310,
            5e-324,
            f64::MIN_POSITIVE,
            1e300,
            -1e300,
            f64::MAX,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for n in 1..=3 {
            let mut idx = vec![0usize; n];
            loop {
                let v: Vec<f64> = idx.iter().map(|&i| special[i]).collect();
                let m = Mat::from_column_slice(n, 1, &v);
                assert!(same(column_norm2(&m), norm2_by_svd(&m)), "{v:?}");
                // next combination
                let mut k = 0;
                while k < n {
                    idx[k] += 1;
                    if idx[k] < special.len() {
                        break;
                    }
                    idx[k] = 0;
                    k += 1;
                }
                if k == n {
                    break;
                }
            }
        }
        proptest::proptest!(proptest::prelude::ProptestConfig::with_cases(20_000), |(
            v in proptest::collection::vec((-1.0f64..1.0, -320i32..309), 1..10)
        )| {
            let v: Vec<f64> = v.iter().map(|&(x, e)| x * 10f64.powi(e)).collect();
            let m = Mat::from_column_slice(v.len(), 1, &v);
            proptest::prop_assert!(same(column_norm2(&m), norm2_by_svd(&m)), "{:?}", v);
        });
    }

    #[test]
    fn zoh_of_double_integrator_is_closed_form() {
        let a = Mat::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = Mat::from_row_slice(2, 1, &[0.0, 1.0]);
        let t = 0.1;
        let (phi, gam) = c2d_zoh(&a, &b, t);
        let phi_ref = Mat::from_row_slice(2, 2, &[1.0, t, 0.0, 1.0]);
        let gam_ref = Mat::from_row_slice(2, 1, &[t * t / 2.0, t]);
        assert!((phi - phi_ref).norm() < 1e-15);
        assert!((gam - gam_ref).norm() < 1e-15);
    }

    #[test]
    fn zoh_of_first_order_lag() {
        let a = Mat::from_element(1, 1, -3.0);
        let b = Mat::from_element(1, 1, 2.0);
        let (phi, gam) = c2d_zoh(&a, &b, 0.2);
        let e = (-0.6f64).exp();
        assert!((phi[(0, 0)] - e).abs() < 1e-15);
        assert!((gam[(0, 0)] - 2.0 / 3.0 * (1.0 - e)).abs() < 1e-15);
    }

    #[test]
    fn placement_double_integrator_matches_closed_form() {
        // x'' = u, poles p1, p2: k = [p1 p2, -(p1 + p2)]
        let a = Mat::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DVector::from_vec(vec![0.0, 1.0]);
        let k = place_single_input(&a, &b, &[c(-2.0, 0.0), c(-3.0, 0.0)]).unwrap();
        assert!(
            (k[0] - 6.0).abs() < 1e-12 && (k[1] - 5.0).abs() < 1e-12,
            "{k}"
        );
        let k = place_single_input(&a, &b, &[c(-1.0, 2.0), c(-1.0, -2.0)]).unwrap();
        assert!(
            (k[0] - 5.0).abs() < 1e-12 && (k[1] - 2.0).abs() < 1e-12,
            "{k}"
        );
    }

    #[test]
    fn placement_refuses_uncontrollable_and_unpaired() {
        let a = Mat::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
        let b = DVector::from_vec(vec![1.0, 0.0]);
        let e = place_single_input(&a, &b, &[c(-3.0, 0.0), c(-4.0, 0.0)]).unwrap_err();
        assert_eq!(e, PlacementError::Uncontrollable { rank: 1, n: 2 });
        let b = DVector::from_vec(vec![1.0, 1.0]);
        let e = place_single_input(&a, &b, &[c(-3.0, 1.0), c(-4.0, 0.0)]).unwrap_err();
        assert!(matches!(e, PlacementError::BadPoles(_)));
    }

    #[test]
    fn controllable_dimension_counts_modes() {
        let a = Mat::from_row_slice(3, 3, &[-1.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, -3.0]);
        let b = Mat::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
        assert_eq!(controllable_dimension(&a, &b), 2);
        let b = Mat::from_row_slice(3, 1, &[1.0, 1.0, 1.0]);
        assert_eq!(controllable_dimension(&a, &b), 3);
    }

    #[test]
    fn lyapunov_solutions_satisfy_their_equations() {
        let f = Mat::from_row_slice(2, 2, &[0.5, 0.2, -0.1, 0.7]);
        let q = Mat::identity(2, 2);
        let p = dlyap(&f, &q).unwrap();
        assert!((f.transpose() * &p * &f - &p + &q).norm() < 1e-12);
        let a = Mat::from_row_slice(2, 2, &[-1.0, 2.0, 0.0, -3.0]);
        let p = clyap(&a, &q).unwrap();
        assert!((a.transpose() * &p + &p * &a + &q).norm() < 1e-12);
    }

    #[test]
    fn dare_scalar_closed_form() {
        // x = a^2 x - a^2 x^2 b^2 / (r + b^2 x) + q with a = 2, b = 1, q = 1, r = 1
        let x = dare(
            &Mat::from_element(1, 1, 2.0),
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 1.0),
        )
        .unwrap()[(0, 0)];
        // x^2 - 4x - 1 = 0 -> x = 2 + sqrt(5)
        assert!((x - (2.0 + 5f64.sqrt())).abs() < 1e-12, "{x}");
    }
}
