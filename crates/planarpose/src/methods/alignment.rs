//! Absolute orientation for the PnP baselines (EPnP, RPnP, RPP-SP): the rotation of the
//! least-squares rigid motion between point sets (Kabsch), its Gauss–Newton polish for thin
//! sets, and the least-squares similarity (Umeyama 1991).
//!
//! Contract: total on finite input, never panics; `None` for degenerate or non-finite input.

use super::support::finite3;
use nalgebra::{Matrix3, Vector3};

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
    let svd = (m / scale).try_svd(true, true, f64::EPSILON, crate::DECOMPOSITION_ITERATIONS)?;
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

#[cfg(test)]
mod tests {
    use super::*;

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
