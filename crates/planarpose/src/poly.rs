//! Real polynomials as coefficient slices, lowest degree first: evaluation, products,
//! derivatives and the real roots of degree ≤ 8 (the P3P/RPnP/RPP-SP quartics and octics, the
//! lens model's fold-over search).
//!
//! Contract: total on finite input, never panics; the root finder's Schur iteration is bounded.

use arrayvec::ArrayVec;
use nalgebra::{Complex, DMatrix};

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
            let Some(schur) = m.try_schur(f64::EPSILON, crate::DECOMPOSITION_ITERATIONS) else {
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

    /// The eigenvalues of the companion matrix are only a start: Newton's polish takes each
    /// root to the rounding of p near it. On seven roots spread over −1.5..4 every root is
    /// within 4e-15 relative and p at it is at its own rounding floor (unpolished, p(−1.5) is
    /// 1.4e-12).
    #[test]
    fn roots_are_polished_to_the_rounding_of_the_polynomial() {
        let want = [-1.5, -0.3, 0.25, 0.9, 1.7, 2.2, 4.0];
        let p = from_roots(&want);
        let got = real_roots(&p, 1e-8);
        assert_eq!(got.len(), want.len());
        let mut worst = 0.0f64;
        for (g, w) in got.iter().zip(&want) {
            worst = worst.max((g - w).abs() / (1.0 + w.abs()));
            assert!(
                poly_eval(&p, *g).abs() <= 8.0 * f64::EPSILON * poly_abs_eval(&p, *g),
                "p({g}) = {:e}",
                poly_eval(&p, *g)
            );
        }
        assert!(worst <= 4e-15, "worst relative root error {worst:e}");
    }

    /// A quadratic whose discriminant is negative by rounding (a near-double root) has its
    /// root: the tolerance is relative to the discriminant's terms, whatever the polynomial's
    /// scale (here coefficients of 1e-2, disc = −4e-13 against terms of 4e-4).
    #[test]
    fn a_near_double_root_of_a_quadratic_is_a_root_at_any_scale() {
        for scale in [1e-2, 1.0, 1e3] {
            let p = [scale * (1.0 + 1e-9), -2.0 * scale, scale];
            let r = real_roots(&p, 1e-8);
            assert!(!r.is_empty(), "scale {scale}: no root");
            assert!(
                r.iter().all(|x| (x - 1.0).abs() < 1e-4),
                "scale {scale}: {r:?}"
            );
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
}
