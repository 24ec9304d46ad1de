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
/// vanishes. Inputs of ordinary scale (‖v‖₁ ≤ 1e10, 1e-30 ≤ Σ|J_ij| ≤ 1e30: every real view)
/// take an unscaled form of the same steps with two divisions instead of seven and R2 composed
/// from R1's parts (`ippe_in_range`); others are first scaled so that no square over- or
/// underflows.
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
    match ippe_in_range(v, j) {
        Some(r) => Ok(r),
        None => ippe_any_scale(v, j),
    }
}

/// Bounds of [`ippe_in_range`]'s inputs: `|v_x| + |v_y| ≤ IN_RANGE_V` (a line of sight within
/// 1e-10 rad of the image plane) and `IN_RANGE_J.0 ≤ Σ|J_ij| ≤ IN_RANGE_J.1` (a model unit
/// between 1e-30 and 1e30 of the view's scale). Inside them no intermediate of the unscaled
/// formulas over- or underflows (see `ippe_in_range`).
pub(crate) const IN_RANGE_V: f64 = 1e10;
/// See [`IN_RANGE_V`].
pub(crate) const IN_RANGE_J: (f64, f64) = (1e-30, 1e30);

/// `v` and `J` within [`IN_RANGE_V`] and [`IN_RANGE_J`] (false for NaN and ±inf).
#[inline(always)]
pub(crate) fn in_range(v: &Vector2<f64>, j: &Matrix2<f64>) -> bool {
    let j_l1 = j[(0, 0)].abs() + j[(0, 1)].abs() + j[(1, 0)].abs() + j[(1, 1)].abs();
    v.x.abs() + v.y.abs() <= IN_RANGE_V && j_l1 >= IN_RANGE_J.0 && j_l1 <= IN_RANGE_J.1
}

/// [`ippe`] for inputs within [`IN_RANGE_V`] and [`IN_RANGE_J`] (`None` outside them, for
/// NaN, or for `J = 0` to rounding): the same rotations to rounding, with two divisions and five
/// square roots where [`ippe_any_scale`] takes seven and six, and inline so that an AVX2
/// caller keeps its instruction set (the square kernel's hot path; `square_batch::poses`
/// mirrors it operation for operation).
///
/// Why it is cheaper, each step an identity of the general path:
/// - No rescaling: within the bounds, `A' = s(s + 1)·B⁻¹·J` has entries in (1e-31, 1e51), so
///   no square or fourth power below leaves the normal range. R depends on A only up to scale
///   and γ = σ₁(A') / (s(s + 1)).
/// - `s(s + 1)·B⁻¹ = [[1 + s + v_y², −v_x v_y], [−v_x v_y, 1 + s + v_x²]]` (from s² = 1 + ‖v‖²):
///   no cancellation, where `1 − v_x²/(s(s + 1))` cancels for large ‖v‖. One reciprocal
///   `r = 1/(s(s + 1))` gives `1/s = (s + 1)·r`, the third column of R_v.
/// - `|z| = |F + iG|·|E − iH| = P·Q` (P, Q = p/2, q/2): a product, not a square root.
/// - `b = ρ·(−sin θ, cos θ) = (−s_w, c_w)·ρ/‖w‖` and `R̃₂₂ = A'/(P + Q)` share one reciprocal
///   `1/((P + Q)·‖w‖)`.
/// - R1 and R2 share all but their signs: with R_v = [P_v | n] (P_v its first two columns),
///   R_v·R̃₁,₂ = [P_v·R̃₂₂ ± n·bᵀ | n·c₃ ± P_v·(c₁, c₂)] — one product for both, where two
///   3 × 3 products built R2 from scratch.
#[inline(always)]
pub(crate) fn ippe_in_range(v: &Vector2<f64>, j: &Matrix2<f64>) -> Option<IppeRotations> {
    if !in_range(v, j) {
        return None;
    }
    let (vx, vy) = (v.x, v.y);
    let (j00, j01, j10, j11) = (j[(0, 0)], j[(0, 1)], j[(1, 0)], j[(1, 1)]);
    let s = (1.0 + (vx * vx + vy * vy)).sqrt();
    let s1 = 1.0 + s;
    let r = 1.0 / (s * s1);
    // M = s(s + 1)·B⁻¹ and A' = M·J.
    let (m00, m01, m11) = (s1 + vy * vy, -(vx * vy), s1 + vx * vx);
    let a00 = m00 * j00 + m01 * j10;
    let a01 = m00 * j01 + m01 * j11;
    let a10 = m01 * j00 + m11 * j10;
    let a11 = m01 * j01 + m11 * j11;
    // The conformal and anticonformal parts (ippe_any_scale's E..H), P = |E + iH| and
    // Q = |F + iG|: σ₁(A') = P + Q, σ₂(A') = |P − Q|.
    let (e, f) = (0.5 * (a00 + a11), 0.5 * (a00 - a11));
    let (g, h) = (0.5 * (a10 + a01), 0.5 * (a10 - a01));
    let big_p = (e * e + h * h).sqrt();
    let big_q = (f * f + g * g).sqrt();
    let sigma1 = big_p + big_q;
    let gamma = sigma1 * r;
    if !(gamma > 0.0) {
        return None;
    }
    // θ of the right singular vectors: e^{2iθ} ∝ z = (F + iG)·(E − iH), e^{iθ} ∝ w = z + |z|
    // (or −i·(z − |z|) near the negative real axis); w = 0 only where b = 0.
    let (zr, zi) = (f * e + g * h, g * e - f * h);
    let zn = big_p * big_q;
    let (cw, sw) = if zr >= 0.0 {
        (zr + zn, zi)
    } else {
        (zi, zn - zr)
    };
    let w2 = cw * cw + sw * sw;
    let (cw, sw, wn) = if w2 > 0.0 {
        (cw, sw, w2.sqrt())
    } else {
        (1.0, 0.0, 1.0)
    };
    let root_pq = zn.sqrt();
    let inv = 1.0 / (sigma1 * wn);
    let ig = wn * inv;
    // ρ = 2√(PQ)/(P + Q) = √(1 − (σ₂/σ₁)²).
    let rho = 2.0 * root_pq * ig;
    let k = 2.0 * root_pq * inv;
    let (mut bx, mut by) = (-sw * k, cw * k);
    // The paper's sign convention: first component of b non-negative.
    if bx < 0.0 || (bx == 0.0 && by < 0.0) {
        (bx, by) = (-bx, -by);
    }
    let (r00, r01, r10, r11) = (a00 * ig, a01 * ig, a10 * ig, a11 * ig);
    // c₃ = c₁ × c₂ of R̃₁'s columns (R̃₂'s is (−c₃ₓ, −c₃ᵧ, c₃_z)).
    let c3 = [
        r10 * by - bx * r11,
        bx * r01 - r00 * by,
        r00 * r11 - r10 * r01,
    ];
    // R_v = [[b00, b01, nx], [b01, b11, ny], [−nx, −ny, nz]] (plane::rotation_z_to at
    // n = [v; 1]/s, with B⁻¹ = M·r).
    let inv_s = s1 * r;
    let (b00, b01, b11) = (m00 * r, m01 * r, m11 * r);
    let n = [vx * inv_s, vy * inv_s, inv_s];
    let pv = [[b00, b01], [b01, b11], [-n[0], -n[1]]];
    let mut r1 = Matrix3::zeros();
    let mut r2 = Matrix3::zeros();
    for i in 0..3 {
        let x0 = pv[i][0] * r00 + pv[i][1] * r10;
        let x1 = pv[i][0] * r01 + pv[i][1] * r11;
        let (y0, y1) = (n[i] * bx, n[i] * by);
        let z = pv[i][0] * c3[0] + pv[i][1] * c3[1];
        let nz = n[i] * c3[2];
        r1[(i, 0)] = x0 + y0;
        r1[(i, 1)] = x1 + y1;
        r1[(i, 2)] = nz + z;
        r2[(i, 0)] = x0 - y0;
        r2[(i, 1)] = x1 - y1;
        r2[(i, 2)] = nz - z;
    }
    Some(IppeRotations {
        gamma,
        r1,
        r2,
        tilt_sine: rho,
    })
}

/// [`ippe`] for any finite input: scaled so that no square over- or underflows, R2 built from
/// scratch (the reference [`ippe_in_range`] is tested against).
pub(crate) fn ippe_any_scale(v: &Vector2<f64>, j: &Matrix2<f64>) -> Result<IppeRotations> {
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
    use crate::rng::SplitMix64;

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

    /// `J` of a plane seen at `v` with inverse depth `gamma`, tilted by `tilt` (rad) from the
    /// line of sight about a random in-plane axis and spun about its normal, and its rotation
    /// `R_v·R̃` (the input and one answer of Problem 16; ρ = sin(tilt)).
    fn view(
        rng: &mut SplitMix64,
        v: Vector2<f64>,
        tilt: f64,
        gamma: f64,
    ) -> (Matrix2<f64>, Matrix3<f64>) {
        let s = (1.0 + v.norm_squared()).sqrt();
        let rv = rotation_z_to(&Vector3::new(v.x / s, v.y / s, 1.0 / s));
        let a = rng.range(0.0, std::f64::consts::TAU);
        let axis = nalgebra::Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0));
        let spin = rng.range(0.0, std::f64::consts::TAU);
        let r = rv
            * nalgebra::Rotation3::from_axis_angle(&axis, tilt).matrix()
            * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), spin).matrix();
        let proj = nalgebra::Matrix2x3::new(1.0, 0.0, -v.x, 0.0, 1.0, -v.y);
        (proj * r.fixed_view::<3, 2>(0, 0) * gamma, r)
    }

    /// The unscaled form with R2 composed from R1's parts, on seeded views from exactly
    /// fronto-parallel to edge-on (rank-1 J), on and far off the axis, at scales across its
    /// range: γ, ρ and one of the rotations equal the truth to rounding (the other its mirror
    /// of Theorem 4), both proper and solving Problem 16; and the scaled form that builds both
    /// from scratch agrees within its own rounding (its B⁻¹ = I − vvᵀ/(s(s + 1)) cancels by
    /// ε·‖v‖², the unscaled form's does not).
    #[test]
    fn in_range_form_equals_the_truth_and_the_scaled_form() {
        let mut rng = SplitMix64::from_name("in_range_form_equals_the_truth_and_the_scaled_form");
        let half_pi = std::f64::consts::FRAC_PI_2;
        let tilts = [
            0.0,
            1e-12,
            1e-9,
            1e-6,
            1e-3,
            0.01,
            0.3,
            1.0,
            1.4,
            half_pi - 1e-6,
            half_pi,
        ];
        for round in 0..500 {
            let v = match round % 5 {
                0 => Vector2::zeros(),
                1 => Vector2::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)),
                2 => Vector2::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)),
                3 => Vector2::new(rng.range(-1e3, 1e3), rng.range(-1e3, 1e3)),
                _ => Vector2::new(rng.range(-1e8, 1e8), 0.0),
            };
            let tilt = tilts[rng.below(tilts.len())];
            let gamma = 10f64.powf(rng.range(-20.0, 20.0));
            let (j, truth) = view(&mut rng, v, tilt, gamma);
            let ctx = format!("v {v:?}, tilt {tilt:e}, gamma {gamma:e}");
            let Some(fast) = ippe_in_range(&v, &j) else {
                panic!("{ctx}: out of range");
            };
            // J's own rounding (ε·‖v‖ relative to its smaller singular value, from the
            // cancelling [I | −v] of its construction) reaches the tilt as ε/ρ
            // (ippe_any_scale's doc), at most √ε.
            let rho = tilt.sin();
            let tol = (1e-14 + (1e-15 / rho).min(1e-7)) * (1.0 + v.norm());
            let tol_gamma = 1e-14 * (1.0 + v.norm());
            assert!(
                (fast.gamma / gamma - 1.0).abs() < tol_gamma,
                "{ctx}: γ {}",
                fast.gamma
            );
            assert!(
                (fast.tilt_sine - rho).abs() < tol,
                "{ctx}: ρ {}",
                fast.tilt_sine
            );
            let err = |r: &Matrix3<f64>| (r - truth).abs().max();
            assert!(err(&fast.r1).min(err(&fast.r2)) < tol, "{ctx}: {fast:?}");
            let proj = nalgebra::Matrix2x3::new(1.0, 0.0, -v.x, 0.0, 1.0, -v.y);
            for r in [&fast.r1, &fast.r2] {
                check_proper(r);
                let back = proj * r.fixed_view::<3, 2>(0, 0) * fast.gamma;
                // [I | −v]·R₃₂ cancels terms of size ‖v‖ (as J's construction did).
                let bound = tol_gamma * j.abs().max();
                assert!((back - j).abs().max() < bound, "{ctx}: {back} vs {j}");
            }
            // Theorem 4: R2 = (I − 2nnᵀ)·R1·diag(1, 1, −1), n the line of sight; b₁ ≥ 0.
            let n = Vector3::new(v.x, v.y, 1.0).normalize();
            let mirror = (Matrix3::identity() - n * n.transpose() * 2.0)
                * fast.r1
                * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
            let e = (mirror - fast.r2).abs().max();
            assert!(e < 1e-14, "{ctx}: mirror {e:e}");
            let b = fast.r1.transpose() * n;
            assert!(b.x >= 0.0 || b.x.abs() < 1e-15, "{ctx}: b {b:?}");
            let reference = ippe_any_scale(&v, &j).unwrap();
            let tol = tol + 1e-15 * v.norm_squared();
            assert!((reference.gamma / fast.gamma - 1.0).abs() < tol, "{ctx}");
            assert!((reference.tilt_sine - fast.tilt_sine).abs() < tol, "{ctx}");
            assert!((reference.r1 - fast.r1).abs().max() < tol, "{ctx}");
            assert!((reference.r2 - fast.r2).abs().max() < tol, "{ctx}");
        }
    }

    /// Outside the unscaled form's bounds (and for NaN) `ippe` takes the scaled form: the same
    /// rotations at any scale of J, and the same refusals.
    #[test]
    fn out_of_range_inputs_take_the_scaled_form() {
        let mut rng = SplitMix64::from_name("out_of_range_inputs_take_the_scaled_form");
        let v = Vector2::new(0.2, -0.1);
        let (j, _) = view(&mut rng, v, 0.4, 1.0);
        let unit = ippe(&v, &j).unwrap();
        for scale in [1e-200, 1e-31, 1e31, 1e200] {
            let js = j * scale;
            assert_eq!(ippe_in_range(&v, &js), None, "{scale:e}");
            let r = ippe(&v, &js).unwrap();
            assert!((r.r1 - unit.r1).abs().max() < 1e-14, "{scale:e}");
            assert!((r.r2 - unit.r2).abs().max() < 1e-14, "{scale:e}");
            assert!(
                (r.gamma / (unit.gamma * scale) - 1.0).abs() < 1e-14,
                "{scale:e}"
            );
        }
        let far = Vector2::new(2e10, 0.0);
        assert_eq!(ippe_in_range(&far, &j), None);
        check_proper(&ippe(&far, &j).unwrap().r1);
        // Inside the bounds, near their edges.
        assert!(ippe_in_range(&v, &(j * (1e-30 / j.abs().sum()))).is_some());
        assert!(ippe_in_range(&v, &(j * (1e30 / j.abs().sum()))).is_some());
        assert!(ippe_in_range(&Vector2::new(1e10, 0.0), &j).is_some());
        for bad in [f64::NAN, f64::INFINITY] {
            let mut jb = j;
            jb[(1, 0)] = bad;
            assert_eq!(ippe_in_range(&v, &jb), None);
            assert!(matches!(ippe(&v, &jb), Err(Error::NonFinite { .. })));
            assert_eq!(ippe_in_range(&Vector2::new(bad, 0.0), &j), None);
        }
    }

    #[test]
    fn rank_one_jacobian_still_solves() {
        let j = Matrix2::new(1.0, 2.0, 0.5, 1.0);
        let r = ippe(&Vector2::new(0.2, -0.1), &j).unwrap();
        check_proper(&r.r1);
        check_proper(&r.r2);
    }
}
