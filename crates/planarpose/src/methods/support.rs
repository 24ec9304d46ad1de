//! Numerical building blocks shared by the PnP baselines (EPnP, RPnP, RPP-SP, P3P): input
//! checks, real roots of small polynomials, absolute orientation.
//!
//! Contract: every function here is total on finite input and never panics. Decompositions are
//! the bounded `try_*` variants of nalgebra, called only on finite matrices, so no input can
//! make them loop forever.

use super::Problem;
use crate::error::Result;
use arrayvec::ArrayVec;
use nalgebra::{Complex, DMatrix, Matrix3, Vector2, Vector3};

/// Iteration cap of every SVD / eigen / Schur call here (each converges in a few dozen).
pub(crate) const DECOMPOSITION_ITERATIONS: usize = 1000;

/// [`crate::validate::check_problem`] on a [`Problem`].
#[inline]
pub(crate) fn check_problem(p: &Problem<'_>, needed: usize) -> Result<()> {
    crate::validate::check_problem(p.u, p.q, needed)
}

pub(crate) fn mean2(p: &[Vector2<f64>]) -> Vector2<f64> {
    let mut c = Vector2::zeros();
    for x in p {
        c += x;
    }
    c / p.len().max(1) as f64
}

/// `[q, 1]` normalised to a unit bearing.
#[inline]
pub(crate) fn bearing(q: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(q.x, q.y, 1.0).normalize()
}

#[inline]
pub(crate) fn lift(u: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(u.x, u.y, 0.0)
}

/// Whether every entry is finite.
#[inline]
pub(crate) fn finite3(m: &Matrix3<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// The rotation `R` maximising `tr(Rᵀ·m)` with det R = +1 (Kabsch): for
/// `m = Σ (bᵢ − b̄)(aᵢ − ā)ᵀ` it is the rotation of the least-squares rigid motion `a → b`.
/// Correct for rank-2 `m` (coplanar points). `None` for non-finite input.
pub(crate) fn kabsch(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !finite3(m) {
        return None;
    }
    let scale = m.abs().max();
    if !(scale > 0.0) {
        return None;
    }
    let svd = (m / scale).try_svd(true, true, f64::EPSILON, DECOMPOSITION_ITERATIONS)?;
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * vt;
    finite3(&r).then_some(r)
}

/// One Gauss–Newton step of the absolute orientation `min_R Σ ‖b′ᵢ − s·R·a′ᵢ‖²` (centred point
/// pairs `a′ᵢ = aᵢ − ā`, `b′ᵢ = bᵢ − b̄`, scale `s`) from `r`, with the residuals computed from
/// the points themselves: `R ← exp([ω]ₓ)·R`, `ω = H⁻¹·Σ pᵢ × eᵢ`, `pᵢ = s·R·a′ᵢ`,
/// `eᵢ = b′ᵢ − pᵢ`, `H = Σ (‖pᵢ‖²·I − pᵢpᵢᵀ)`.
///
/// The SVD of the cross-covariance determines the rotation about a thin set's long axis only
/// to ε·(σ₁/σ₂)² of its principal spreads (rounding of size ε·σ₁² mixes the two smaller
/// singular directions); the explicit residuals of this step bring it to ε·σ₁/σ₂. At the
/// least-squares optimum (any noise) the step is zero to rounding, so it changes nothing there.
/// Returns `r` when the step is undefined (collinear or non-finite points).
pub(crate) fn polish_rotation(
    r: &Matrix3<f64>,
    s: f64,
    a: impl Iterator<Item = Vector3<f64>> + Clone,
    b: impl Iterator<Item = Vector3<f64>> + Clone,
) -> Matrix3<f64> {
    let (mut am, mut bm, mut n) = (Vector3::zeros(), Vector3::zeros(), 0.0);
    for (x, y) in a.clone().zip(b.clone()) {
        am += x;
        bm += y;
        n += 1.0;
    }
    am /= n;
    bm /= n;
    let (mut h, mut g) = (Matrix3::zeros(), Vector3::zeros());
    for (x, y) in a.zip(b) {
        let p = r * (x - am) * s;
        let e = (y - bm) - p;
        h += Matrix3::identity() * p.norm_squared() - p * p.transpose();
        g += p.cross(&e);
    }
    let Some(w) = h.lu().solve(&g) else {
        return *r;
    };
    let polished = crate::pose::rvec_to_rotation(&w) * r;
    if w.iter().all(|x| x.is_finite()) && finite3(&polished) {
        polished
    } else {
        *r
    }
}

/// Least-squares similarity `b ≈ s·R·a + t` (Umeyama 1991) from point pairs; returns `(R, t)`
/// with the scale folded into `t` (`t = b̄ − s·R·ā`), as RPnP's final 3D alignment does.
/// `None` when the pairs are degenerate or non-finite.
pub(crate) fn similarity_alignment(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let n = a.len().min(b.len());
    if n < 3 {
        return None;
    }
    let (mut am, mut bm) = (Vector3::zeros(), Vector3::zeros());
    for i in 0..n {
        am += a[i];
        bm += b[i];
    }
    am /= n as f64;
    bm /= n as f64;
    let mut m = Matrix3::zeros();
    let mut var_a = 0.0;
    for i in 0..n {
        let (da, db) = (a[i] - am, b[i] - bm);
        m += db * da.transpose();
        var_a += da.norm_squared();
    }
    let r = kabsch(&m)?;
    // s = tr(Rᵀ m) / Σ‖aᵢ − ā‖².
    let s = (r.transpose() * m).trace() / var_a;
    let r = polish_rotation(&r, s, a[..n].iter().copied(), b[..n].iter().copied());
    let t = bm - r * am * s;
    (s.is_finite() && t.iter().all(|x| x.is_finite())).then_some((r, t))
}

// ---------------------------------------------------------------------------------------------
// Polynomials: coefficient slices, lowest degree first.

/// `p(x)` by Horner's rule.
#[inline]
pub(crate) fn poly_eval(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// `(p(x), p'(x))` by Horner's rule.
#[inline]
fn poly_eval_d(p: &[f64], x: f64) -> (f64, f64) {
    let (mut v, mut d) = (0.0, 0.0);
    for &c in p.iter().rev() {
        d = d * x + v;
        v = v * x + c;
    }
    (v, d)
}

/// `Σ |cₖ|·|x|ᵏ`: the scale of the rounding error of [`poly_eval`] at `x`.
fn poly_abs_eval(p: &[f64], x: f64) -> f64 {
    let ax = x.abs();
    p.iter().rev().fold(0.0, |acc, &c| acc * ax + c.abs())
}

/// Product of two polynomials into `out` (which must hold `a.len() + b.len() − 1` terms).
pub(crate) fn poly_mul(a: &[f64], b: &[f64], out: &mut [f64]) {
    out.iter_mut().for_each(|x| *x = 0.0);
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
}

/// Derivative of `p` into `out` (`p.len() − 1` terms).
pub(crate) fn poly_derivative(p: &[f64], out: &mut [f64]) {
    for (k, o) in out.iter_mut().enumerate() {
        *o = p[k + 1] * (k + 1) as f64;
    }
}

/// The real roots of the polynomial `p` (degree ≤ 8, lowest coefficient first), ascending.
///
/// Method: eigenvalues of the balanced companion matrix (bounded real Schur iteration), kept when
/// their imaginary part is below `imag_tol·(1 + |z|)` — a near-double real root shows up as a
/// complex pair with an imaginary part of order √ε — then polished by Newton's method on `p`
/// itself (so a tiny leading coefficient only costs the far-away roots), and deduplicated.
/// Non-finite coefficients give no roots.
pub(crate) fn real_roots(p: &[f64], imag_tol: f64) -> ArrayVec<f64, 8> {
    let mut out = ArrayVec::new();
    if p.is_empty() || p.len() > 9 || p.iter().any(|c| !c.is_finite()) {
        return out;
    }
    let scale = p.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if !(scale > 0.0) {
        return out;
    }
    // Effective degree: drop leading coefficients that are zero to rounding.
    let mut d = p.len() - 1;
    while d > 0 && p[d].abs() <= 1e-15 * scale {
        d -= 1;
    }
    let mut cand: ArrayVec<f64, 8> = ArrayVec::new();
    match d {
        0 => return out,
        1 => cand.push(-p[0] / p[1]),
        2 => {
            let (a, b, c) = (p[2], p[1], p[0]);
            let disc = b * b - 4.0 * a * c;
            let tol = imag_tol * (b * b + (4.0 * a * c).abs());
            if disc >= -tol {
                let sq = disc.max(0.0).sqrt();
                // Stable form: no cancellation between −b and ±√disc.
                let qv = -0.5 * (b + b.signum() * sq);
                if qv != 0.0 {
                    cand.push(qv / a);
                    cand.push(c / qv);
                } else {
                    cand.push(0.0);
                }
            }
        }
        _ => {
            let mut m = DMatrix::<f64>::zeros(d, d);
            for i in 1..d {
                m[(i, i - 1)] = 1.0;
            }
            for i in 0..d {
                m[(i, d - 1)] = -p[i] / p[d];
            }
            if m.iter().any(|x| !x.is_finite()) {
                return out;
            }
            balance(&mut m);
            let Some(schur) = m.try_schur(f64::EPSILON, DECOMPOSITION_ITERATIONS) else {
                return out;
            };
            let eig: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
            for z in eig {
                if z.re.is_finite() && z.im.abs() <= imag_tol * (1.0 + z.norm()) {
                    cand.push(z.re);
                }
            }
        }
    }
    for x0 in cand {
        let x = newton_polish(p, x0);
        if !x.is_finite() {
            continue;
        }
        // Drop duplicates (a double root found twice, or two eigenvalues of one pair).
        if out
            .iter()
            .any(|&y: &f64| (y - x).abs() <= 1e-10 * (1.0 + x.abs()))
        {
            continue;
        }
        if out.try_push(x).is_err() {
            break;
        }
    }
    out.sort_by(|a, b| a.total_cmp(b));
    out
}

/// Newton's method on `p` from `x0`, keeping the iterate with the smallest `|p|`.
fn newton_polish(p: &[f64], x0: f64) -> f64 {
    let mut best = x0;
    let mut best_v = poly_eval(p, x0).abs();
    let mut x = x0;
    for _ in 0..30 {
        let (v, dv) = poly_eval_d(p, x);
        if v == 0.0 || dv == 0.0 || !dv.is_finite() {
            break;
        }
        let step = v / dv;
        let next = x - step;
        if !next.is_finite() {
            break;
        }
        let nv = poly_eval(p, next).abs();
        if nv < best_v {
            best = next;
            best_v = nv;
        }
        x = next;
        if step.abs() <= 4.0 * f64::EPSILON * x.abs() || nv <= f64::EPSILON * poly_abs_eval(p, x) {
            break;
        }
    }
    best
}

/// Diagonal similarity balancing (Parlett & Reinsch), powers of two, bounded sweeps.
fn balance(m: &mut DMatrix<f64>) {
    let d = m.nrows();
    for _ in 0..32 {
        let mut converged = true;
        for i in 0..d {
            let mut c = 0.0f64;
            let mut r = 0.0f64;
            for k in 0..d {
                if k != i {
                    c += m[(k, i)].abs();
                    r += m[(i, k)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut steps = 0;
            while c < r / 2.0 && steps < 64 {
                c *= 2.0;
                r /= 2.0;
                f *= 2.0;
                steps += 1;
            }
            while c >= r * 2.0 && steps < 128 {
                c /= 2.0;
                r *= 2.0;
                f /= 2.0;
                steps += 1;
            }
            if c + r < 0.95 * s {
                converged = false;
                for k in 0..d {
                    m[(k, i)] *= f;
                    m[(i, k)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_roots(r: &[f64]) -> Vec<f64> {
        let mut p = vec![1.0];
        for &x in r {
            let mut q = vec![0.0; p.len() + 1];
            poly_mul(&p, &[-x, 1.0], &mut q);
            p = q;
        }
        p
    }

    #[test]
    fn roots_of_products_of_linear_factors() {
        let cases: &[&[f64]] = &[
            &[1.0],
            &[-2.0, 3.5],
            &[0.1, 0.2, 5.0],
            &[-3.0, -1.0, 0.5, 2.0, 7.0],
            &[-1.5, -0.3, 0.25, 0.9, 1.7, 2.2, 4.0],
            &[1e-3, 1.0, 1e3],
        ];
        for r in cases {
            let p = from_roots(r);
            let got = real_roots(&p, 1e-8);
            assert_eq!(got.len(), r.len(), "{r:?} -> {got:?}");
            let mut want = r.to_vec();
            want.sort_by(|a, b| a.total_cmp(b));
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-12 * (1.0 + w.abs()), "{g} vs {w}");
            }
        }
    }

    #[test]
    fn complex_pairs_are_not_real_roots() {
        // (x² + 1)(x − 2)(x² + 2x + 5): one real root.
        let mut a = vec![0.0; 4];
        poly_mul(&[1.0, 0.0, 1.0], &[-2.0, 1.0], &mut a);
        let mut p = vec![0.0; 6];
        poly_mul(&a, &[5.0, 2.0, 1.0], &mut p);
        let r = real_roots(&p, 1e-8);
        assert_eq!(r.len(), 1);
        assert!((r[0] - 2.0).abs() < 1e-13);
    }

    #[test]
    fn degenerate_polynomials_do_not_panic() {
        assert!(real_roots(&[], 1e-8).is_empty());
        assert!(real_roots(&[0.0, 0.0, 0.0], 1e-8).is_empty());
        assert!(real_roots(&[1.0, f64::NAN, 2.0], 1e-8).is_empty());
        assert!(real_roots(&[3.0], 1e-8).is_empty());
        let r = real_roots(&[1e-300, 1e300, 0.0, 0.0, 1e-300], 1e-8);
        assert!(r.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn kabsch_recovers_a_rotation_from_coplanar_points() {
        let r = crate::pose::rvec_to_rotation(&Vector3::new(0.3, -1.2, 2.0));
        let a: Vec<Vector3<f64>> = (0..5)
            .map(|i| Vector3::new((i as f64).sin(), (i as f64 * 1.7).cos(), 0.0))
            .collect();
        let b: Vec<Vector3<f64>> = a
            .iter()
            .map(|x| r * x + Vector3::new(1.0, 2.0, 3.0))
            .collect();
        let (rr, t) = similarity_alignment(&a, &b).unwrap();
        assert!((rr - r).norm() < 1e-13);
        assert!((t - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-13);
    }
}
