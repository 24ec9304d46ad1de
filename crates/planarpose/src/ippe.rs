//! Infinitesimal Plane-based Pose Estimation (Collins & Bartoli, IJCV 2014), Algorithms 1 and 2.
//!
//! Contract: `ippe(v, J)` → (γ, R1, R2) for any finite v and J ≠ 0 (Algorithm 1, Eqs. 22–24);
//! `solve_canonical(u, q, H, u0)` → the two poses of canonical model points `u` (centred, z = 0)
//! seen at normalised image points `q` through the homography `H` (Algorithm 2, Eqs. 13–14, 36).
//! Neither allocates.

use crate::error::{Error, Result};
use crate::homography::normalization::centred_moments;
use crate::plane::rotation_z_to;
use crate::pose::Pose;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// The output of Algorithm 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IppeRotations {
    /// γ: the inverse depth of the point `u0` (Eq. 22), > 0.
    pub gamma: f64,
    /// The two rotations of Eq. 24; R2 is R1 reflected about the plane whose normal is the line of
    /// sight `[vᵀ 1]ᵀ` (Theorem 4). Both are proper rotations.
    /// Order: R1's `b` (Eq. 24; row 3, columns 1–2 of `R_vᵀ·R1`) has `b₁ ≥ 0`, R2's is `−b`.
    pub r1: Matrix3<f64>,
    /// The second rotation of Eq. 24 (see `r1`).
    pub r2: Matrix3<f64>,
    /// ρ = ‖b‖ of Eq. 24: the sine of the angle between the plane's normal and the line of
    /// sight through `u0` (0 for a fronto-parallel view, where its rounding is worst).
    pub tilt_sine: f64,
}

/// Algorithm 1: solves `γ·[I₂ | −v]·R₃₂ = J`, `R₃₂ᵀR₃₂ = I₂`, `γ > 0` (Problem 16).
///
/// `v`: the image (normalised coordinates) of the point `u0` where the local transform is
/// taken; `J`: the 2×2 Jacobian of the model-to-image transform there (normalised units per
/// model unit). `v = 0` is a normal input (`R_v = I`).
///
/// Numerics. `R_v` (Eq. 23) and `B⁻¹` are written in closed form in `v`, without dividing by
/// `|v|` (so `v = 0` is exact) and without a determinant. γ = σ₁(A) is computed as `(p + q)/2`
/// with `p = |(a+d, b−c)|`, `q = |(a−d, b+c)|`, which has no cancellation. The rank-1 completion
/// `b` of Eq. 24 is `ρ·v₂`, where v₂ is A's right singular vector of σ₂ and
/// `ρ = √(1 − (σ₂/σ₁)²) = 2√(pq)/(p+q)`: no square root of a rounding-negative number, and the
/// completed columns are orthonormal to rounding even where one diagonal entry of `I − R̃₂₂ᵀR̃₂₂`
/// vanishes.
///
/// ```
/// use planarpose::ippe;
/// use planarpose::nalgebra::{Matrix2, Matrix3, Vector2};
///
/// // A fronto-parallel plane at depth 2 seen on the optical axis: J = I/2, γ = 1/2, R = I.
/// let r = ippe(&Vector2::zeros(), &(Matrix2::identity() * 0.5))?;
/// assert!((r.gamma - 0.5).abs() < 1e-15);
/// assert!((r.r1 - Matrix3::identity()).norm() < 1e-12);
/// # Ok::<(), planarpose::Error>(())
/// ```
pub fn ippe(v: &Vector2<f64>, j: &Matrix2<f64>) -> Result<IppeRotations> {
    if !(v.x.is_finite() && v.y.is_finite()) || j.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite {
            what: "ippe input (v, J)",
            index: 0,
        });
    }
    // R depends on J only up to scale, γ linearly: work with J/max|J| so that no square below
    // over- or underflows for any finite J.
    let jscale = j.abs().max();
    if !(jscale > 0.0) {
        return Err(Error::DegenerateHomography);
    }
    // Divisions are ~15 cycles of latency each: one reciprocal per scale, then multiplications.
    let j = &(j * (1.0 / jscale));
    // R_v and B⁻¹ in closed form from s = ‖[v; 1]‖: with n = [v; 1]/s, Eq. 23 is
    // R_v = I + [e_z × n]ₓ + [e_z × n]ₓ²/(1 + n_z), and [I₂ | −v]·R_v = [B | 0] with
    // B = I + v·vᵀ/(s + 1), whose inverse (Sherman–Morrison) is B⁻¹ = I − v·vᵀ/(s(s + 1)).
    // One square root and one division, instead of a determinant and three divisions.
    // Products are formed as (vᵢ/s)·(vⱼ/(s + 1)), each factor ≤ 1, so no ‖v‖ over- or
    // underflows them; s itself is scaled when ‖v‖² would overflow.
    let vmax = v.x.abs().max(v.y.abs());
    let s = if vmax < 1e150 {
        (1.0 + v.norm_squared()).sqrt()
    } else {
        let (x, y, o) = (v.x / vmax, v.y / vmax, 1.0 / vmax);
        vmax * (o * o + x * x + y * y).sqrt()
    };
    let inv_s = 1.0 / s;
    let rv = rotation_z_to(&Vector3::new(v.x * inv_s, v.y * inv_s, inv_s));
    // B⁻¹ = I − v·vᵀ/(s(s + 1)) is the top-left block of R_v.
    let b_inv: Matrix2<f64> = rv.fixed_view::<2, 2>(0, 0).into_owned();
    let a = b_inv * j;
    let ascale = a.abs().max();
    if !(ascale > 0.0) || !ascale.is_finite() {
        return Err(Error::DegenerateHomography);
    }
    let a = a * (1.0 / ascale);
    let jscale = jscale * ascale;

    let (a00, a01, a10, a11) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    let p = ((a00 + a11) * (a00 + a11) + (a01 - a10) * (a01 - a10)).sqrt();
    let q = ((a00 - a11) * (a00 - a11) + (a01 + a10) * (a01 + a10)).sqrt();
    let gamma_unit = 0.5 * (p + q);
    let gamma = gamma_unit * jscale;
    if !(gamma > 0.0) || !gamma.is_finite() {
        return Err(Error::DegenerateHomography);
    }
    let r22 = a * (1.0 / gamma_unit);

    // Right singular vector of the smaller singular value, without trigonometry. With
    // E, F, G, H the conformal and anticonformal parts, A = Q·Rot(a2) + R·Rot(a1)·diag(1, −1)
    // (Q = p/2, R = q/2, a2 = arg(E + iH), a1 = arg(F + iG)), and the right singular vectors are
    // the columns of Rot(θ), θ = (a1 − a2)/2: e^{2iθ} ∝ z = (F + iG)·(E − iH), and e^{iθ} is the
    // direction of z + |z| (or, near the negative real axis, of −i·(z − |z|), up to a sign that
    // the convention below fixes). No cancellation: E..H come straight from A's entries.
    let (e, f) = (0.5 * (a00 + a11), 0.5 * (a00 - a11));
    let (g, h) = (0.5 * (a10 + a01), 0.5 * (a10 - a01));
    let (zr, zi) = (f * e + g * h, g * e - f * h);
    // Plain square roots, not hypot: A = B⁻¹J/max|J| has entries of order 1 (no overflow).
    let zn = (zr * zr + zi * zi).sqrt();
    let (cw, sw) = if zr >= 0.0 {
        (zr + zn, zi)
    } else {
        (zi, zn - zr)
    };
    let wn = (cw * cw + sw * sw).sqrt();
    let (cos_t, sin_t) = if wn > 0.0 {
        (cw * (1.0 / wn), sw * (1.0 / wn))
    } else {
        (1.0, 0.0)
    };
    let rho = 2.0 * (p * q).sqrt() / (p + q);
    let mut bvec = Vector2::new(-sin_t * rho, cos_t * rho);
    // The paper's sign convention: first component of b non-negative.
    if bvec.x < 0.0 || (bvec.x == 0.0 && bvec.y < 0.0) {
        bvec = -bvec;
    }

    let c1 = Vector3::new(r22[(0, 0)], r22[(1, 0)], bvec.x);
    let c2 = Vector3::new(r22[(0, 1)], r22[(1, 1)], bvec.y);
    let c3 = c1.cross(&c2);
    let rt1 = Matrix3::from_columns(&[c1, c2, c3]);
    let rt2 = Matrix3::new(
        r22[(0, 0)],
        r22[(0, 1)],
        -c3.x,
        r22[(1, 0)],
        r22[(1, 1)],
        -c3.y,
        -bvec.x,
        -bvec.y,
        c3.z,
    );
    Ok(IppeRotations {
        gamma,
        r1: rv * rt1,
        r2: rv * rt2,
        tilt_sine: rho,
    })
}

/// Point `u0` mapped by `H` (Eq. 13): `v = π(H·[u0, 1])`.
#[inline]
pub fn transfer(h: &Matrix3<f64>, u0: &Vector2<f64>) -> Vector2<f64> {
    let w = h[(2, 0)] * u0.x + h[(2, 1)] * u0.y + h[(2, 2)];
    Vector2::new(
        (h[(0, 0)] * u0.x + h[(0, 1)] * u0.y + h[(0, 2)]) / w,
        (h[(1, 0)] * u0.x + h[(1, 1)] * u0.y + h[(1, 2)]) / w,
    )
}

/// Jacobian of `u ↦ π(H·[u, 1])` at `u0` (Eq. 14, for any `H[2,2]`).
///
/// Note: the paper's Eq. (14) prints the `u0` correction terms with `u_x` and `u_y` swapped;
/// differentiating the quotient gives `J11·w² = H11·w − H31·(H11·ux + H12·uy + H13)`, which is
/// what is computed here (see PARITY.md).
#[inline]
pub fn jacobian(h: &Matrix3<f64>, u0: &Vector2<f64>) -> Matrix2<f64> {
    let w = h[(2, 0)] * u0.x + h[(2, 1)] * u0.y + h[(2, 2)];
    let nx = h[(0, 0)] * u0.x + h[(0, 1)] * u0.y + h[(0, 2)];
    let ny = h[(1, 0)] * u0.x + h[(1, 1)] * u0.y + h[(1, 2)];
    let iw2 = 1.0 / (w * w);
    Matrix2::new(
        (h[(0, 0)] * w - h[(2, 0)] * nx) * iw2,
        (h[(0, 1)] * w - h[(2, 1)] * nx) * iw2,
        (h[(1, 0)] * w - h[(2, 0)] * ny) * iw2,
        (h[(1, 1)] * w - h[(2, 1)] * ny) * iw2,
    )
}

/// Translation of Eq. (36) for rotation `r`: the linear least-squares `t` minimising
/// `Σ ‖R₁₂·[uᵢ, 0] + t₁₂ − (r₃·[uᵢ, 0] + t₃)·qᵢ‖²`.
///
/// Solved by eliminating `t₁₂` in closed form, which leaves a centred 1-D problem in `t₃`;
/// `q_mean` and `q_spread2 = Σ‖qᵢ − q̄‖²` are shared by both candidates.
pub fn translation(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    r: &Matrix3<f64>,
    q_mean: &Vector2<f64>,
    q_spread2: f64,
) -> Vector3<f64> {
    let [t] = translations(u, q, [r], q_mean, q_spread2);
    t
}

/// [`translation`] for several rotations in one pass over the data.
pub fn translations<const K: usize>(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    r: [&Matrix3<f64>; K],
    q_mean: &Vector2<f64>,
    q_spread2: f64,
) -> [Vector3<f64>; K] {
    let mut num = [0.0; K];
    let mut p_mean = [Vector2::zeros(); K];
    let mut aq_mean = [Vector2::zeros(); K];
    for (ui, qi) in u.iter().zip(q) {
        let d = qi - q_mean;
        for k in 0..K {
            let r = r[k];
            let px = r[(0, 0)] * ui.x + r[(0, 1)] * ui.y;
            let py = r[(1, 0)] * ui.x + r[(1, 1)] * ui.y;
            let a = r[(2, 0)] * ui.x + r[(2, 1)] * ui.y;
            num[k] += (px - a * qi.x) * d.x + (py - a * qi.y) * d.y;
            p_mean[k] += Vector2::new(px, py);
            aq_mean[k] += qi * a;
        }
    }
    let inv_n = 1.0 / u.len() as f64;
    let inv_spread2 = 1.0 / q_spread2;
    std::array::from_fn(|k| {
        let t3 = num[k] * inv_spread2;
        let t12 = (aq_mean[k] - p_mean[k]) * inv_n + q_mean * t3;
        Vector3::new(t12.x, t12.y, t3)
    })
}

/// Algorithm 2 in the canonical frame: the two IPPE poses (unsorted: R1's pose first).
///
/// `u`: canonical model points (centred on their centroid, on z = 0); `q`: normalised image
/// points; `h`: a homography from `u` to `q`; `u0`: where on the plane to take the local
/// transform (the centroid, `0`, is the paper's choice). Errors when `J = 0` relative to the data
/// (a rank < 2 homography) or when `u0` maps to infinity.
pub fn solve_canonical(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    h: &Matrix3<f64>,
    u0: &Vector2<f64>,
) -> Result<[Pose; 2]> {
    let (q_mean, q_spread2) = centred_moments(q);
    solve_canonical_with_moments(u, q, h, u0, &q_mean, q_spread2)
}

/// [`solve_canonical`] with the image moments already computed.
pub fn solve_canonical_with_moments(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    h: &Matrix3<f64>,
    u0: &Vector2<f64>,
    q_mean: &Vector2<f64>,
    q_spread2: f64,
) -> Result<[Pose; 2]> {
    // u0 maps to infinity when w vanishes against the terms of H·[u0, 1] (a unit-free test: the
    // first two columns of H scale with 1/(model unit), u0 with the unit).
    let at_centroid = u0.x == 0.0 && u0.y == 0.0 && h[(2, 2)] == 1.0;
    if !at_centroid {
        let w = h[(2, 0)] * u0.x + h[(2, 1)] * u0.y + h[(2, 2)];
        let mag = (0..3)
            .map(|r| (h[(r, 0)] * u0.x).abs() + (h[(r, 1)] * u0.y).abs() + h[(r, 2)].abs())
            .fold(0.0, f64::max);
        if !(w.abs() > 1e-12 * mag) {
            return Err(Error::DegenerateHomography);
        }
    }
    // Algorithm 2, lines 5–9 (at the centroid with H₃₃ = 1, w = 1 and the quotients are exact).
    let (v, j) = (transfer(h, u0), jacobian(h, u0));
    // J = 0 relative to the data: compare with the image spread per unit of model spread.
    let u_spread2: f64 = u.iter().map(|x| (x - u0).norm_squared()).sum::<f64>();
    let data_scale = (q_spread2 / u_spread2.max(f64::MIN_POSITIVE)).sqrt();
    if !(j.norm() > 1e-12 * data_scale) || !(q_spread2 > 0.0) {
        return Err(Error::DegenerateHomography);
    }
    let rot = ippe(&v, &j)?;
    let [t1, t2] = translations(u, q, [&rot.r1, &rot.r2], q_mean, q_spread2);
    let mut poses = [Pose::new(rot.r1, t1), Pose::new(rot.r2, t2)];
    // Near fronto-parallel (to the line of sight through u0) the tilt of Eq. 24 is
    // b = ρ·v₂ with ρ² = 1 − (σ₂/σ₁)², a difference of nearly equal numbers: J's relative
    // rounding ε_J reaches the rotation as ε_J/ρ (1e-6 rad for four random points seen exactly
    // fronto-parallel). There, and only for noise-free data, the candidates are polished on the
    // data, which determine the tilt to rounding (the perspective terms are linear in it).
    if !(rot.tilt_sine >= FRONTO_PARALLEL_TILT) {
        // Four points: J may carry up to FOUR_POINT_BOUND_FACTOR × the four-point bound, and the
        // tilt then up to its square root; a misfit within that is rounding's, not noise.
        let misfit = match (u, q) {
            ([u0, u1, u2, u3], [q0, q1, q2, q3]) => (crate::validate::FOUR_POINT_BOUND_FACTOR
                * crate::validate::four_point_error_bound(
                    &[*u0, *u1, *u2, *u3],
                    &[*q0, *q1, *q2, *q3],
                ))
            .sqrt(),
            _ => 0.0,
        };
        for p in &mut poses {
            *p = crate::refine::polish_noise_free(p, u, q, misfit);
        }
    }
    Ok(poses)
}

/// Below this sine of the angle between the plane's normal and the line of sight through `u0`,
/// the rank-1 completion of Eq. 24 has lost at least three digits to rounding (its error is
/// ε_J/ρ), and [`solve_canonical`] polishes noise-free candidates on the data.
pub const FRONTO_PARALLEL_TILT: f64 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;

    fn check_proper(r: &Matrix3<f64>) {
        assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn v_zero_gives_rv_identity_and_proper_rotations() {
        let j = Matrix2::new(0.9, 0.1, -0.05, 0.7);
        let r = ippe(&Vector2::zeros(), &j).unwrap();
        check_proper(&r.r1);
        check_proper(&r.r2);
        // γ·R₂₂ = J when v = 0.
        let r22 = r.r1.fixed_view::<2, 2>(0, 0) * r.gamma;
        assert!((r22 - j).abs().max() < 1e-14);
    }

    #[test]
    fn zero_jacobian_is_an_error() {
        assert_eq!(
            ippe(&Vector2::new(0.1, 0.2), &Matrix2::zeros()),
            Err(Error::DegenerateHomography)
        );
    }

    #[test]
    fn rank_one_jacobian_still_solves() {
        let j = Matrix2::new(1.0, 2.0, 0.5, 1.0);
        let r = ippe(&Vector2::new(0.2, -0.1), &j).unwrap();
        check_proper(&r.r1);
        check_proper(&r.r2);
    }
}
