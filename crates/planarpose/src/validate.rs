//! Input validation shared by every entry point: counts, finiteness, and the conditioning rules
//! that decide, from the data and relative to its spread, whether a configuration determines a
//! pose (an error names what is degenerate; nothing ill-posed is answered with a pose).

use crate::error::{Error, Result};
use crate::homography::normalization::Whitening;
use crate::pose::{Candidate, Pose};
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};

/// Below this [`general_position`] measure the model points are refused as having fewer than
/// four points in general position.
pub const GENERAL_POSITION_TOLERANCE: f64 = 1e-5;

/// Above this first-order bound on the relative rounding error of the four-point homography
/// ([`four_point_error_bound`]) a closed-form pose may miss the 1e-9 exactness promise (the pose
/// error was measured at most 6.1 times the bound): the candidates of noise-free data are then
/// polished on the data ([`crate::refine::polish_noise_free`]); see [`check_model_conditioning`].
pub const FOUR_POINT_ERROR_LIMIT: f64 = 1e-10;

/// Above this bound four points are refused as ill-conditioned: rounding alone could then move
/// a closed-form pose of noisy data by 6.1 × 1e-7 ≈ 6e-7 relative, as much as the smallest
/// noise the noise-free gate tells apart from none ([`crate::refine::NOISE_FREE_RMS`], 1e-6),
/// so the answer would no longer be the data's.
pub const FOUR_POINT_REFUSAL_LIMIT: f64 = 1e-7;

/// Below this ratio of the second to the first principal variance, model points are collinear
/// (the rule of `plane::canonicalize`, applied again to a [`crate::methods::Problem`] given
/// directly).
pub const MODEL_COLLINEARITY: f64 = 1e-10;
/// Below this ratio, image points are collinear: the plane passes through the camera centre.
pub const IMAGE_COLLINEARITY: f64 = 1e-12;

/// Checks a canonical problem given directly to a method (which [`crate::methods::estimate`]
/// would have checked): equal counts, at least `needed` points, finite values, model points
/// neither coincident nor collinear, image points not collinear.
pub fn check_problem(u: &[Vector2<f64>], q: &[Vector2<f64>], needed: usize) -> Result<()> {
    check_counts(u.len(), q.len(), needed)?;
    check_finite_points("object_points", u)?;
    check_finite_points("image_points", q)?;
    let (l1, l2) = principal_variances("object_points", u)?;
    if !(l1 > 0.0) {
        return Err(Error::CoincidentPoints);
    }
    if !(l2 > MODEL_COLLINEARITY * l1) {
        return Err(Error::CollinearPoints);
    }
    let (m1, m2) = principal_variances("image_points", q)?;
    if !(m1 > 0.0) || !(m2 > IMAGE_COLLINEARITY * m1) {
        return Err(Error::DegenerateHomography);
    }
    Ok(())
}

/// Checks that the model and image point arrays correspond one to one and hold at least
/// `needed` points.
pub fn check_counts(model: usize, image: usize, needed: usize) -> Result<()> {
    if model != image {
        return Err(Error::CountMismatch {
            object: model,
            image,
        });
    }
    if model < needed {
        return Err(Error::TooFewPoints { needed, got: model });
    }
    Ok(())
}

/// The first non-finite point of `pts`, as an error naming the array `what`.
pub fn check_finite_points(what: &'static str, pts: &[Vector2<f64>]) -> Result<()> {
    match pts
        .iter()
        .position(|x| !(x.x.is_finite() && x.y.is_finite()))
    {
        Some(index) => Err(Error::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// The first non-finite row of a row-major `(N, D)` array, as an error naming the array `what`.
#[inline]
pub fn check_finite_rows<const D: usize>(what: &'static str, rows: &[[f64; D]]) -> Result<()> {
    match rows.iter().position(|r| !r.iter().all(|x| x.is_finite())) {
        Some(index) => Err(Error::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// A pose given as input (to a refinement) must be finite.
pub fn check_finite_pose(pose: &Pose) -> Result<()> {
    if pose.r.iter().chain(pose.t.iter()).all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite {
            what: "pose",
            index: 0,
        })
    }
}

/// How far 2D points are from having no four points in general position (no three collinear),
/// in (0, 1]: 1 for a square's corners or a uniform grid, 0 for a configuration whose points,
/// all but at most one, are collinear (which includes ≤ 3 distinct points).
///
/// Definition. The homographies fixing every point form a group whose Lie algebra is the null
/// space of the 2n × 8 system `(E·[uᵢ, 1]) × [uᵢ, 1] = 0` in the trace-free 3 × 3 matrix `E`:
/// it is trivial exactly when four of the points are in general position. With `M` the 8 × 8
/// normal matrix of that system on whitened points (unit covariance, so an elongated target is
/// not penalised for its aspect ratio), the measure is `8 / √(tr M · tr M⁻¹)`, within a factor
/// √8 of `√(λ_min(M)/λ_mean(M))`. It is affine invariant, continuous, and grows with the
/// distance of the nearly collinear point from its line (it is proportional to it when small).
/// Its rounding floor is ~√ε ≈ 1e-8, far below [`GENERAL_POSITION_TOLERANCE`].
///
/// Computed from the moments of degree ≤ 4 of the whitened points: one pass, no allocation.
pub fn general_position(u: &[Vector2<f64>]) -> f64 {
    match Whitening::of(u) {
        Ok(w) => general_position_whitened(u, &w),
        Err(_) => 0.0,
    }
}

/// [`general_position`] with the whitening of `u` already known.
pub fn general_position_whitened(u: &[Vector2<f64>], w: &Whitening) -> f64 {
    let mut m = QuarticMoments::default();
    for p in u {
        m.add(&w.apply(p));
    }
    m.general_position()
}

/// The moments `Σ xⁱyʲ`, `i + j ≤ 4`, of whitened points, accumulated one point at a time.
#[derive(Debug, Clone, Copy, Default)]
struct QuarticMoments {
    m: [[f64; 5]; 5],
}

impl QuarticMoments {
    #[inline]
    fn add(&mut self, a: &Vector2<f64>) {
        let m = &mut self.m;
        let (x, y) = (a.x, a.y);
        let (x2, y2, xy) = (x * x, y * y, x * y);
        m[0][0] += 1.0;
        m[1][0] += x;
        m[0][1] += y;
        m[2][0] += x2;
        m[1][1] += xy;
        m[0][2] += y2;
        m[3][0] += x2 * x;
        m[2][1] += x2 * y;
        m[1][2] += xy * y;
        m[0][3] += y2 * y;
        m[4][0] += x2 * x2;
        m[3][1] += x2 * xy;
        m[2][2] += x2 * y2;
        m[1][3] += xy * y2;
        m[0][4] += y2 * y2;
    }

    /// The [`general_position`] measure of the points added.
    fn general_position(&self) -> f64 {
        let m8 = self.normal_matrix();
        measure_from_traces(m8.trace(), trace_of_inverse(m8))
    }

    /// The 8 × 8 normal matrix `M` of [`general_position`] for the points added.
    fn normal_matrix(&self) -> SMatrix<f64, 8, 8> {
        let m = &self.m;
        // With E trace-free, E = [[e0, e1, e2], [e3, e4, e5], [e6, e7, −e0 − e4]], the two rows
        // of (E·ã) × ã = 0 at ã = (x, y, 1) are gₓ·e and g_y·e with
        //   gₓ = (2x, y, 1, 0, x, 0, −x², −xy),  g_y = (y, 0, 0, x, 2y, 1, −xy, −y²),
        // so every entry of the 8 × 8 normal matrix M = Σ gₓgₓᵀ + g_y g_yᵀ is a combination of
        // the moments: each component is c·xⁱyʲ, listed as (c, i, j).
        const GX: [(f64, usize, usize); 8] = [
            (2.0, 1, 0),
            (1.0, 0, 1),
            (1.0, 0, 0),
            (0.0, 0, 0),
            (1.0, 1, 0),
            (0.0, 0, 0),
            (-1.0, 2, 0),
            (-1.0, 1, 1),
        ];
        const GY: [(f64, usize, usize); 8] = [
            (1.0, 0, 1),
            (0.0, 0, 0),
            (0.0, 0, 0),
            (1.0, 1, 0),
            (2.0, 0, 1),
            (1.0, 0, 0),
            (-1.0, 1, 1),
            (-1.0, 0, 2),
        ];
        let mut m8 = SMatrix::<f64, 8, 8>::zeros();
        for a in 0..8 {
            for b in a..8 {
                let ((ca, ia, ja), (cb, ib, jb)) = (GX[a], GX[b]);
                let ((da, ka, la), (db, kb, lb)) = (GY[a], GY[b]);
                let v = ca * cb * m[ia + ib][ja + jb] + da * db * m[ka + kb][la + lb];
                m8[(a, b)] = v;
                m8[(b, a)] = v;
            }
        }
        m8
    }
}

/// `tr M⁻¹` of a symmetric positive definite 8 × 8 matrix (`None` when Cholesky fails).
fn trace_of_inverse(m8: SMatrix<f64, 8, 8>) -> Option<f64> {
    let chol = m8.cholesky()?;
    // tr M⁻¹ = ‖L⁻¹‖²_F, L⁻¹ by forward substitution column by column (lower triangular).
    let l = chol.l_dirty();
    let mut trace_inv = 0.0;
    for j in 0..8 {
        let mut x = [0.0f64; 8];
        for i in j..8 {
            let mut acc = if i == j { 1.0 } else { 0.0 };
            for k in j..i {
                acc -= l[(i, k)] * x[k];
            }
            x[i] = acc / l[(i, i)];
            trace_inv += x[i] * x[i];
        }
    }
    Some(trace_inv)
}

/// Point counts from which [`check_general_position`] tries [`general_position_lower_bound`]
/// first (below, the exact measure costs about as much).
const FAST_GENERAL_POSITION_MIN_POINTS: usize = 32;
/// Points sampled by [`general_position_lower_bound`].
const GENERAL_POSITION_SAMPLES: usize = 16;
/// [`general_position_lower_bound`] accepts alone from this many times
/// [`GENERAL_POSITION_TOLERANCE`].
const FAST_GENERAL_POSITION_MARGIN: f64 = 10.0;

/// A lower bound on [`general_position`] from one cheap pass over the points and the exact
/// normal matrix of a few of them (~4 times fewer instructions than the measure at n = 500).
///
/// Why it is a lower bound. The measure is `8/√(tr M · tr M⁻¹)`, `M = Σᵢ Mᵢ` with each
/// `Mᵢ = gₓgₓᵀ + g_y g_yᵀ` positive semi-definite (the rows of point i). For any subset S of
/// distinct points, `M ⪰ M_S = Σ_{i∈S} Mᵢ`, so when `M_S` is positive definite
/// `M⁻¹ ⪯ M_S⁻¹` and `tr M⁻¹ ≤ tr M_S⁻¹`. The trace needs no matrix:
/// `‖gₓ‖² + ‖g_y‖² = 6r² + 2 + r⁴` with `r² = x² + y²` the whitened radius, so
/// `tr M = Σᵢ (r⁴ᵢ + 6r²ᵢ + 2)` (`r²` from the inverse covariance, [`Whitening::radius_form`]). Hence `general_position ≥ 8/√(tr M · tr M_S⁻¹)` (and the
/// `min(1, ·)` keeps the order). S: `GENERAL_POSITION_SAMPLES` points, one per equal block
/// of indices at a varying offset in its block (so that neither a grid's rows nor a regular
/// index pattern makes the sample collinear), whitened by the same [`Whitening`] as the
/// measure.
///
/// Rounding: the bound is used only from `FAST_GENERAL_POSITION_MARGIN` × the tolerance
/// (1e-4). There `κ(M_S) ≤ tr M_S · tr M_S⁻¹ ≤ 64/1e-8`, so `tr M_S⁻¹` is computed to
/// ~1e-5 relative, the sum `tr M` to ~n·ε: the bound's own value is accurate to far better
/// than the factor 10, and the exact measure is then ≥ 1e-4·(1 − 1e-5) > 1e-5 (its rounding is
/// ~√ε absolute, see [`general_position`]). Every point set the bound cannot certify goes to
/// the exact measure, so every decision is the exact measure's; `0` when it cannot decide.
fn general_position_lower_bound(u: &[Vector2<f64>], w: &Whitening) -> f64 {
    let n = u.len();
    if n < GENERAL_POSITION_SAMPLES {
        return 0.0;
    }
    // Σ r⁴ + 6r² over independent lanes (the one pass over all points; 2n added after).
    let (c, [qa, qb, qc]) = w.radius_form();
    let term = |p: &Vector2<f64>| {
        let (dx, dy) = (p.x - c.x, p.y - c.y);
        let r2 = qa * dx * dx + 2.0 * qb * dx * dy + qc * dy * dy;
        r2 * (r2 + 6.0)
    };
    let mut lanes = [0.0f64; 4];
    let chunks = u.chunks_exact(4);
    let rest: f64 = chunks.remainder().iter().map(term).sum();
    for chunk in chunks {
        for (lane, p) in lanes.iter_mut().zip(chunk) {
            *lane += term(p);
        }
    }
    let trace = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + rest + 2.0 * n as f64;
    let stride = n / GENERAL_POSITION_SAMPLES;
    let mut sample = QuarticMoments::default();
    for k in 0..GENERAL_POSITION_SAMPLES {
        // Distinct indices: k·stride + (offset < stride).
        sample.add(&w.apply(&u[k * stride + (5 * k + 3) % stride]));
    }
    measure_from_traces(trace, trace_of_inverse(sample.normal_matrix()))
}

/// `min(1, 8/√(tr M · tr M⁻¹))`, 0 when `M` is not positive definite or the value not finite.
fn measure_from_traces(trace: f64, trace_inv: Option<f64>) -> f64 {
    let Some(trace_inv) = trace_inv else {
        return 0.0;
    };
    let g = 8.0 / (trace * trace_inv).sqrt();
    if g.is_finite() {
        g.min(1.0)
    } else {
        0.0
    }
}

/// Refuses model points without four points in general position ([`general_position`] below
/// [`GENERAL_POSITION_TOLERANCE`]): no homography, hence no IPPE pose, is defined by them.
pub fn check_general_position(u: &[Vector2<f64>]) -> Result<()> {
    let Ok(w) = Whitening::of(u) else {
        return Err(Error::NotInGeneralPosition {
            measure: 0.0,
            tolerance: GENERAL_POSITION_TOLERANCE,
        });
    };
    if u.len() >= FAST_GENERAL_POSITION_MIN_POINTS
        && general_position_lower_bound(u, &w)
            >= FAST_GENERAL_POSITION_MARGIN * GENERAL_POSITION_TOLERANCE
    {
        return Ok(());
    }
    let g = general_position_whitened(u, &w);
    if g < GENERAL_POSITION_TOLERANCE {
        return Err(Error::NotInGeneralPosition {
            measure: g,
            tolerance: GENERAL_POSITION_TOLERANCE,
        });
    }
    Ok(())
}

/// The two principal variances of a 2D point set (largest first) about its centroid, two-pass;
/// the smaller one in the product form that keeps it accurate. `(0, 0)` when the points
/// coincide; an error naming the array `what` when their squares overflow.
pub fn principal_variances(what: &'static str, p: &[Vector2<f64>]) -> Result<(f64, f64)> {
    let (c, _) = crate::homography::normalization::centred_moments(p);
    let (mut a, mut b, mut d) = (0.0, 0.0, 0.0);
    for x in p {
        let e = x - c;
        a += e.x * e.x;
        b += e.x * e.y;
        d += e.y * e.y;
    }
    let disc = ((a - d) * (a - d) + 4.0 * b * b).sqrt();
    let l1 = 0.5 * (a + d + disc);
    if !l1.is_finite() {
        return Err(Error::Overflow(what));
    }
    if !(l1 > 0.0) {
        return Ok((0.0, 0.0));
    }
    Ok((l1, ((a * d - b * b) / l1).max(0.0)))
}

/// The conditioning rules of the homography-based pose, on canonical model points `u` seen at
/// normalised image points `q`. Returns whether the candidates need the noise-free polish.
///
/// 1. Four points in general position ([`check_general_position`], a property of the model).
/// 2. With exactly four points the homography through them has no redundancy: it fits the
///    rounding of the data exactly, and for thin or nearly degenerate quadrilaterals that
///    rounding is amplified far beyond ε. [`four_point_error_bound`] bounds, to first order, the
///    relative error of the homography's pose-bearing columns from the condition number of the
///    normalised 8 × 8 system. On 20,000 exact four-point scenes (aspect 1:1 to 1:1000, half
///    with a nearly collinear triple) and 10,000 uniform ones the pose error of IPPE was at most
///    6.1 times the bound and that of the homography decompositions 3.2 times
///    (`tests/hostile.rs` holds it). Hence:
///    - bound ≤ [`FOUR_POINT_ERROR_LIMIT`] (1e-10): every closed form is exact to 1e-9 (`false`);
///    - up to [`FOUR_POINT_REFUSAL_LIMIT`] (1e-7): solved, and the candidates are polished by
///      Gauss–Newton when the data are noise-free (`true`; noisy data keep the closed form's
///      answer, whose rounding error is then below the noise's);
///    - above: refused with [`Error::IllConditioned`] (measure: the bound).
///
///    Five or more points need no such rule (the estimators' polishing passes use the
///    redundancy).
///
/// Both measures are unit-free and monotonic in the distance of the worst point from
/// degeneracy. With four points the bound decides alone (it includes the model's nearness to
/// a collinear triple, and above the exactness limit the polish makes every accepted answer
/// exact); the general-position measure is computed only when it refuses, to name the error.
pub fn check_model_conditioning(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<bool> {
    if u.len() == 4 {
        return check_four_points(u, q);
    }
    check_general_position(u).map(|()| false)
}

/// Rule 2 of [`check_model_conditioning`] (four points only; more points pass with `false`).
pub(crate) fn check_four_points(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<bool> {
    if let ([u0, u1, u2, u3], [q0, q1, q2, q3]) = (u, q) {
        let (u, q) = ([*u0, *u1, *u2, *u3], [*q0, *q1, *q2, *q3]);
        // The cheap evaluation decides alone only far below the exactness limit, where its
        // difference from the LU evaluation is ~1e-9 relative (see `four_point_error_bound_fast`):
        // every decision, and every reported bound, is the LU evaluation's.
        if four_point_error_bound_fast(&u, &q) <= FOUR_POINT_ERROR_LIMIT / FAST_BOUND_MARGIN {
            return Ok(false);
        }
        let bound = four_point_error_bound(&u, &q);
        if bound <= FOUR_POINT_REFUSAL_LIMIT {
            return Ok(bound > FOUR_POINT_ERROR_LIMIT);
        }
        check_general_position(&u)?;
        if bound == f64::INFINITY {
            // An exactly singular system with the model in general position: the image points
            // are coincident or three of them collinear, which the estimators name.
            return Ok(false);
        }
        return Err(Error::IllConditioned {
            what: "four points forming an elongated or nearly degenerate quadrilateral (in the \
                   model or in the image)",
            measure: bound,
            limit: FOUR_POINT_REFUSAL_LIMIT,
        });
    }
    Ok(false)
}

/// Pose error measured at most this many times [`four_point_error_bound`] (IPPE; 3.2 for the
/// homography decompositions), over the scenes of `tests/hostile.rs`.
pub const FOUR_POINT_BOUND_FACTOR: f64 = 6.1;

/// First-order bound on the relative rounding error of the homography through four
/// correspondences `u[i] → q[i]`, in the model's own units (see [`check_model_conditioning`]).
///
/// With both point sets normalised isotropically (Hartley) the homography `H_n` is the solution
/// of the 8 × 8 system `Â·h = b̂` (`h₃₃ = 1`). A backward-stable solve, or rounding of the data at
/// the level ε relative to the normalised scale, moves it by at most `ε·κ(Â)` relative, with
/// `κ(Â) = ‖Â‖_F·‖Â⁻¹‖_F` (the standard perturbation bound of a linear system). Mapped back to
/// the user's coordinates, `H = N_q⁻¹·H_n·N_u`, the first two columns of `H` — which carry the
/// pose — inherit `‖δH[:, :2]‖ ≤ ‖N_q⁻¹‖·‖δH_n‖·s_u`, so their relative error is bounded by
/// `ε·κ(Â)·‖N_q⁻¹‖·‖H_n‖ / ‖N_q⁻¹·H_n[:, :2]‖`: the second factor grows when the image points
/// are far from the optical axis relative to their spread (their rounding is relative to the
/// offset). Infinite when `Â` is singular (three points collinear in either set, or coincident
/// points). Fixed-size, no allocation: one 8 × 8 LU with partial pivoting.
pub fn four_point_error_bound(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> f64 {
    use crate::homography::normalization::Normalization;
    let (Ok(nu), Ok(nq)) = (Normalization::of(u), Normalization::of(q)) else {
        return f64::INFINITY;
    };
    let mut a = [[0.0f64; 8]; 8];
    let mut h = [0.0f64; 8];
    for i in 0..4 {
        let (p, w) = (nu.apply(&u[i]), nq.apply(&q[i]));
        a[2 * i] = [p.x, p.y, 1.0, 0.0, 0.0, 0.0, -w.x * p.x, -w.x * p.y];
        a[2 * i + 1] = [0.0, 0.0, 0.0, p.x, p.y, 1.0, -w.y * p.x, -w.y * p.y];
        h[2 * i] = w.x;
        h[2 * i + 1] = w.y;
    }
    let norm_a = a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    let Some((lu, perm)) = lu8(a) else {
        return f64::INFINITY;
    };
    // ‖Â⁻¹‖_F from the columns Â⁻¹·eⱼ, and h = Â⁻¹·b̂, with the same factors.
    let mut inv_norm2 = 0.0;
    for j in 0..8 {
        let mut e = [0.0; 8];
        e[j] = 1.0;
        let x = lu8_solve(&lu, &perm, e);
        inv_norm2 += x.iter().map(|v| v * v).sum::<f64>();
    }
    let h = lu8_solve(&lu, &perm, h);
    bound_from(norm_a, inv_norm2, &h, &nq)
}

/// The last step of both evaluations of the four-point bound: `ε·κ(Â)` mapped to the pose
/// columns of `H` (see [`four_point_error_bound`]), from `‖Â‖_F`, `‖Â⁻¹‖²_F` and `H_n`.
fn bound_from(
    norm_a: f64,
    inv_norm2: f64,
    h: &[f64; 8],
    nq: &crate::homography::normalization::Normalization,
) -> f64 {
    let kappa = norm_a * inv_norm2.sqrt();
    let hn = nalgebra::Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    let nq_inv = nq.inverse_matrix();
    let cols = (nq_inv * hn.fixed_view::<3, 2>(0, 0)).norm();
    let bound = f64::EPSILON * kappa * nq_inv.norm() * hn.norm() / cols;
    if bound.is_nan() {
        f64::INFINITY
    } else {
        bound
    }
}

/// The fast evaluation of the four-point bound decides alone only when it is this many times
/// below [`FOUR_POINT_ERROR_LIMIT`].
const FAST_BOUND_MARGIN: f64 = 4.0;

/// [`four_point_error_bound`] by block elimination of the 8 × 8 system instead of an LU
/// factorisation and nine solves (~6 times fewer instructions): the same quantity, equal to the
/// LU evaluation up to rounding.
///
/// Write the rows of the normalised model points as `P̃` (4 × 3, rows `(pᵢ, 1)`), their
/// coordinates as `Q` (4 × 2), the normalised image coordinates as the diagonals `Dₓ`, `D_y`, and
/// `h = (a, b, c)` (the rows of `H_n`, `h₃₃ = 1`). The system is `P̃a − DₓQc = rₓ`,
/// `P̃b − D_yQc = r_y`. With `n` the left null vector of `P̃` (`nᵢ = (−1)ⁱ det` of the other three
/// rows: signed triangle areas) the two projections `nᵀ·(…)` leave the 2 × 2 system
/// `S·c = (nᵀrₓ, nᵀr_y)`, `S = −(QᵀDₓn, QᵀD_yn)ᵀ`; then `a = G(rₓ + DₓQc)`, `b = G(r_y + D_yQc)`
/// with `G = (P̃ᵀP̃)⁻¹P̃ᵀ` (any left inverse gives the same solution, the right-hand side being in
/// the range of `P̃`). So the columns of `Â⁻¹` for `rₓ = eᵢ` and for `r_y = eᵢ` are
/// `(Gᵢ + nᵢα₀, nᵢβ₀, nᵢσ₀)` and `(nᵢα₁, Gᵢ + nᵢβ₁, nᵢσ₁)`, with `σₛ` the columns of `S⁻¹`,
/// `αₛ = GDₓQσₛ`, `βₛ = GD_yQσₛ`. Since `Gn = (P̃ᵀP̃)⁻¹(P̃ᵀn) = 0` the cross terms vanish and
///
/// `‖Â⁻¹‖²_F = 2·tr (P̃ᵀP̃)⁻¹ + ‖n‖²·Σₛ (‖αₛ‖² + ‖βₛ‖² + ‖σₛ‖²)`,
///
/// a sum of positive terms (no cancellation). `‖Â‖²_F = Σᵢ 2(‖pᵢ‖² + 1) + ‖wᵢ‖²‖pᵢ‖²`.
///
/// Why the fast value may decide alone below `FOUR_POINT_ERROR_LIMIT / FAST_BOUND_MARGIN`: both
/// evaluations compute the same `‖Â‖`, `‖Â⁻¹‖` and `H_n` from the same normalised entries, each
/// with a relative error of order `c·ε·κ(Â)`, `c` a small constant: the LU one by backward
/// stability of the solves; this one because every factor it inverts is no worse conditioned than
/// `Â` itself (`[P̃; 0]` is three columns of `Â`, so `κ(P̃) ≤ κ(Â)`; `S⁻¹·nᵀ` is the `c` block of
/// `Â⁻¹` (so `‖S⁻¹‖·‖n‖ ≤ ‖Â⁻¹‖`) and `‖S‖ ≤ √2·‖n‖·‖Â‖`, so `κ(S) ≤ √2·κ(Â)`; `n` and `tr (P̃ᵀP̃)⁻¹` are products of those).
/// The final factor `‖N_q⁻¹‖‖H_n‖/‖N_q⁻¹H_n[:, :2]‖` is ≥ 1, so a fast value ≤ 2.5e-11 means
/// `ε·κ(Â) ≤ ~2.5e-11` and both evaluations agree to ~`c`·2.5e-11 relative: the LU value is
/// then below 1e-10 as well, and the decision (`false`, no polish) is the same. Anywhere else the
/// LU evaluation decides (and is the value reported). Non-finite fast values fall through too.
/// `tests::fast_four_point_bound_agrees_with_lu` compares the two over thin, nearly collinear
/// and degenerate quadrilaterals.
fn four_point_error_bound_fast(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> f64 {
    use crate::homography::normalization::Normalization;
    let (Ok(nu), Ok(nq)) = (Normalization::of(u), Normalization::of(q)) else {
        return f64::INFINITY;
    };
    let p = u.map(|x| nu.apply(&x));
    let w = q.map(|x| nq.apply(&x));
    // Signed area of the triangle (a, b, c): det of the rows (a, 1), (b, 1), (c, 1).
    let area = |a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>| {
        (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y)
    };
    let nv = [
        area(&p[1], &p[2], &p[3]),
        -area(&p[0], &p[2], &p[3]),
        area(&p[0], &p[1], &p[3]),
        -area(&p[0], &p[1], &p[2]),
    ];
    let (mut sxx, mut sxy, mut syy, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut gx, mut gy) = (Vector2::zeros(), Vector2::zeros());
    let mut norm_a2 = 0.0;
    for i in 0..4 {
        let (pi, wi) = (&p[i], &w[i]);
        sxx += pi.x * pi.x;
        sxy += pi.x * pi.y;
        syy += pi.y * pi.y;
        sx += pi.x;
        sy += pi.y;
        gx += pi * (nv[i] * wi.x);
        gy += pi * (nv[i] * wi.y);
        let pp = pi.norm_squared();
        norm_a2 += 2.0 * (pp + 1.0) + wi.norm_squared() * pp;
    }
    let Some(ptp_inv) = Matrix3::new(sxx, sxy, sx, sxy, syy, sy, sx, sy, 4.0).try_inverse() else {
        return f64::INFINITY;
    };
    let Some(s_inv) = Matrix2::new(-gx.x, -gx.y, -gy.x, -gy.y).try_inverse() else {
        return f64::INFINITY;
    };
    // G·r for a 4-vector r: (P̃ᵀP̃)⁻¹·P̃ᵀr.
    let apply_g = |r: [f64; 4]| {
        let mut t = Vector3::zeros();
        for i in 0..4 {
            t += Vector3::new(p[i].x, p[i].y, 1.0) * r[i];
        }
        ptp_inv * t
    };
    let mut spread = 0.0;
    for s in 0..2 {
        let sigma = s_inv.column(s).into_owned();
        let v: [f64; 4] = std::array::from_fn(|i| p[i].dot(&sigma));
        let alpha = apply_g(std::array::from_fn(|i| w[i].x * v[i]));
        let beta = apply_g(std::array::from_fn(|i| w[i].y * v[i]));
        spread += alpha.norm_squared() + beta.norm_squared() + sigma.norm_squared();
    }
    let n2: f64 = nv.iter().map(|x| x * x).sum();
    let inv_norm2 = 2.0 * ptp_inv.trace() + n2 * spread;
    // The solution itself, for the last factor.
    let nx: f64 = (0..4).map(|i| nv[i] * w[i].x).sum();
    let ny: f64 = (0..4).map(|i| nv[i] * w[i].y).sum();
    let c = s_inv * Vector2::new(nx, ny);
    let a = apply_g(std::array::from_fn(|i| w[i].x * (1.0 + p[i].dot(&c))));
    let b = apply_g(std::array::from_fn(|i| w[i].y * (1.0 + p[i].dot(&c))));
    let h = [a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y];
    bound_from(norm_a2.sqrt(), inv_norm2, &h, &nq)
}

/// LU factors (unit lower and upper in one array) of an 8 × 8 matrix with partial pivoting,
/// and the row permutation; `None` when a pivot vanishes. Fixed-size, on the stack.
// Indexed loops: the row update reads row k while writing row i of the same array (an iterator
// form copies the pivot row and measured 15 % more instructions on the four-point path).
#[allow(clippy::needless_range_loop)]
fn lu8(mut a: [[f64; 8]; 8]) -> Option<([[f64; 8]; 8], [usize; 8])> {
    let mut perm: [usize; 8] = std::array::from_fn(|i| i);
    for k in 0..8 {
        let p = (k..8).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
        if !(a[p][k] != 0.0) {
            return None;
        }
        a.swap(k, p);
        perm.swap(k, p);
        let inv = 1.0 / a[k][k];
        for i in k + 1..8 {
            let f = a[i][k] * inv;
            a[i][k] = f;
            for j in k + 1..8 {
                a[i][j] -= f * a[k][j];
            }
        }
    }
    Some((a, perm))
}

/// Solves `A·x = b` with the factors of [`lu8`].
fn lu8_solve(lu: &[[f64; 8]; 8], perm: &[usize; 8], b: [f64; 8]) -> [f64; 8] {
    let mut x: [f64; 8] = std::array::from_fn(|i| b[perm[i]]);
    for i in 1..8 {
        for k in 0..i {
            x[i] -= lu[i][k] * x[k];
        }
    }
    for i in (0..8).rev() {
        for k in i + 1..8 {
            x[i] -= lu[i][k] * x[k];
        }
        x[i] /= lu[i][i];
    }
    x
}

/// The finishing check of every entry point (solve, solve_normalized, solve_square*,
/// methods::estimate, refine): a candidate whose pose or RMS is not finite is an error, never a
/// result. A point on the camera plane gives [`Error::PointOnCameraPlane`]; anything else
/// non-finite comes from overflow (coordinates beyond the representable scale).
pub fn check_finite(c: &Candidate) -> Result<()> {
    // NaN and ±inf propagate through a sum, so one test covers all twelve entries and the RMS
    // (a finite sum can only overflow for values near 1e308, which are rejected as well).
    let sum: f64 = c.pose.r.iter().chain(c.pose.t.iter()).sum::<f64>() + c.rms;
    if sum.is_finite() {
        return Ok(());
    }
    let pose_finite = c
        .pose
        .r
        .iter()
        .chain(c.pose.t.iter())
        .all(|x| x.is_finite());
    if pose_finite && c.rms == f64::INFINITY && !c.in_front {
        return Err(Error::PointOnCameraPlane);
    }
    Err(Error::Overflow(if pose_finite {
        "the RMS reprojection error"
    } else {
        "a pose candidate"
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Rule 2 of [`check_model_conditioning`] as it was before the fast bound: the LU
    /// evaluation decides alone.
    fn check_four_points_lu(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> Result<bool> {
        let bound = four_point_error_bound(u, q);
        if bound <= FOUR_POINT_REFUSAL_LIMIT {
            return Ok(bound > FOUR_POINT_ERROR_LIMIT);
        }
        check_general_position(u)?;
        if bound == f64::INFINITY {
            return Ok(false);
        }
        Err(Error::IllConditioned {
            what: "",
            measure: bound,
            limit: FOUR_POINT_REFUSAL_LIMIT,
        })
    }

    type Quad = [Vector2<f64>; 4];

    /// A random homography image of `u`: a perspective map with a random tilt, in front.
    fn image_of(rng: &mut SplitMix64, u: &[Vector2<f64>; 4], offset: f64) -> [Vector2<f64>; 4] {
        let h = Matrix3::new(
            rng.range(0.5, 1.5),
            rng.range(-0.5, 0.5),
            rng.range(-1.0, 1.0) * offset,
            rng.range(-0.5, 0.5),
            rng.range(0.5, 1.5),
            rng.range(-1.0, 1.0) * offset,
            rng.range(-0.3, 0.3),
            rng.range(-0.3, 0.3),
            rng.range(2.0, 5.0),
        );
        u.map(|p| {
            let x = h * Vector3::new(p.x, p.y, 1.0);
            Vector2::new(x.x / x.z, x.y / x.z)
        })
    }

    /// Uniform, thin (1:1 to 1:1e6) and nearly degenerate (a triple collinear to 1e-1..1e-14 of
    /// the spread, in the model or the image) quadrilaterals, and exactly degenerate ones.
    fn quads(rng: &mut SplitMix64, count: usize) -> Vec<(Quad, Quad)> {
        (0..count)
            .map(|k| {
                let aspect = 10f64.powf(-rng.range(0.0, 6.0));
                let mut u: [Vector2<f64>; 4] = std::array::from_fn(|_| {
                    Vector2::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5) * aspect)
                });
                let off = 10f64.powf(-rng.range(1.0, 14.0));
                match k % 5 {
                    1 => u[2] = (u[0] + u[1]) * 0.5 + Vector2::new(0.0, off),
                    2 => u[3] = u[1],
                    3 => u[2] = u[0] * 0.3 + u[1] * 0.7,
                    _ => {}
                }
                let shift = 10f64.powf(rng.range(-2.0, 1.0));
                let mut q = image_of(rng, &u, shift);
                if k % 5 == 4 {
                    q[1] = (q[0] + q[2]) * 0.5 + Vector2::new(off, -off);
                }
                (u, q)
            })
            .collect()
    }

    #[test]
    fn fast_four_point_bound_agrees_with_lu() {
        let mut rng = SplitMix64::from_name("fast_four_point_bound_agrees_with_lu");
        let (mut fast_decided, mut worst) = (0, 0.0f64);
        for (u, q) in quads(&mut rng, 50_000) {
            let (fast, lu) = (
                four_point_error_bound_fast(&u, &q),
                four_point_error_bound(&u, &q),
            );
            if lu <= FOUR_POINT_REFUSAL_LIMIT {
                let rel = (fast - lu).abs() / lu;
                assert!(rel <= 1e-6, "fast {fast:e} vs LU {lu:e}");
                if lu <= FOUR_POINT_ERROR_LIMIT {
                    worst = worst.max(rel);
                }
            }
            if fast <= FOUR_POINT_ERROR_LIMIT / FAST_BOUND_MARGIN {
                fast_decided += 1;
                assert!(lu <= FOUR_POINT_ERROR_LIMIT, "fast {fast:e}, LU {lu:e}");
            } else {
                // The fast path is not lost on well-conditioned quadrilaterals.
                assert!(
                    lu > FOUR_POINT_ERROR_LIMIT / (2.0 * FAST_BOUND_MARGIN),
                    "LU {lu:e}"
                );
            }
            // The decision and any reported measure are the LU evaluation's.
            assert_eq!(
                format!("{:?}", check_four_points(&u, &q)),
                format!("{:?}", check_four_points_lu(&u, &q)).replace("what: \"\"", "what: \"four points forming an elongated or nearly degenerate quadrilateral (in the model or in the image)\""),
            );
        }
        eprintln!("fast path decided {fast_decided} of 50000; worst relative difference below 1e-10: {worst:e}");
        assert!(fast_decided > 5_000, "{fast_decided}");
    }

    /// The general-position rule as it was before the lower bound: the exact measure decides.
    fn check_general_position_exact(u: &[Vector2<f64>]) -> Result<()> {
        let g = general_position(u);
        if g < GENERAL_POSITION_TOLERANCE {
            return Err(Error::NotInGeneralPosition {
                measure: g,
                tolerance: GENERAL_POSITION_TOLERANCE,
            });
        }
        Ok(())
    }

    /// Point sets for the general-position rule: random boards (uniform, elongated to 1:1e4,
    /// row-major grids, rings), the hostile sweeps (all but one point within 1e-1..1e-12 of a
    /// line, in index order or shuffled; three nearly collinear clusters), and exactly
    /// degenerate sets (collinear but one, three distinct places).
    fn point_sets(rng: &mut SplitMix64) -> Vec<(String, Vec<Vector2<f64>>)> {
        let mut sets = Vec::new();
        let turn = |rng: &mut SplitMix64, p: Vec<Vector2<f64>>| {
            let a = rng.range(0.0, std::f64::consts::TAU);
            let (c, s) = (a.cos(), a.sin());
            let o = Vector2::new(rng.range(-1e3, 1e3), rng.range(-1e3, 1e3));
            p.into_iter()
                .map(|x| o + Vector2::new(c * x.x - s * x.y, s * x.x + c * x.y))
                .collect::<Vec<_>>()
        };
        for k in 0..300 {
            let n = 32 + rng.below(970);
            let aspect = 10f64.powf(-rng.range(0.0, 4.0));
            let p = (0..n)
                .map(|_| Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0) * aspect))
                .collect();
            sets.push((format!("uniform {k} n {n} aspect {aspect:e}"), turn(rng, p)));
        }
        for (cols, rows) in [
            (8, 4),
            (10, 10),
            (16, 32),
            (32, 16),
            (7, 9),
            (64, 2),
            (2, 64),
        ] {
            let p = (0..rows)
                .flat_map(|r| (0..cols).map(move |c| Vector2::new(c as f64, r as f64)))
                .collect();
            sets.push((format!("grid {cols}x{rows}"), turn(rng, p)));
        }
        for n in [32, 100, 1000] {
            let p = (0..n)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / n as f64;
                    Vector2::new(a.cos(), a.sin())
                })
                .collect();
            sets.push((format!("ring {n}"), turn(rng, p)));
        }
        for k in 1..=12 {
            let d = 10f64.powi(-k);
            for n in [32, 200] {
                // All but one point within d of a line (alternating sides), one well off it.
                let mut p: Vec<Vector2<f64>> = (0..n - 1)
                    .map(|i| Vector2::new(i as f64, if i % 3 == 1 { d * n as f64 } else { 0.0 }))
                    .collect();
                p.push(Vector2::new(n as f64 / 2.0, 0.3 * n as f64));
                sets.push((format!("line+1 n {n} offset {d:e}"), turn(rng, p.clone())));
                for i in (1..p.len()).rev() {
                    p.swap(i, rng.below(i + 1));
                }
                sets.push((format!("line+1 shuffled n {n} offset {d:e}"), turn(rng, p)));
                // Three clusters of nearly coincident points: the measure is the clusters'.
                let three = [
                    Vector2::new(0.0, 0.0),
                    Vector2::new(1.0, 0.0),
                    Vector2::new(0.3, 0.8),
                ];
                let p = (0..n)
                    .map(|i| three[i % 3] + Vector2::new(rng.range(-d, d), rng.range(-d, d)))
                    .collect();
                sets.push((format!("three clusters n {n} size {d:e}"), turn(rng, p)));
            }
        }
        for n in [32, 40, 500] {
            let mut p: Vec<Vector2<f64>> =
                (0..n - 1).map(|i| Vector2::new(i as f64, 0.0)).collect();
            p.push(Vector2::new(3.0, 2.0));
            sets.push((format!("collinear+1 n {n}"), p));
            let three = [
                Vector2::new(0.0, 0.0),
                Vector2::new(1.0, 0.0),
                Vector2::new(0.3, 0.8),
            ];
            sets.push((
                format!("three places n {n}"),
                (0..n).map(|i| three[i % 3]).collect(),
            ));
        }
        sets
    }

    #[test]
    fn general_position_lower_bound_is_sufficient() {
        let mut rng = SplitMix64::from_name("general_position_lower_bound_is_sufficient");
        let (mut fast, mut total) = (0, 0);
        for (name, u) in point_sets(&mut rng) {
            total += 1;
            let g = general_position(&u);
            let lower = Whitening::of(&u)
                .map(|w| general_position_lower_bound(&u, &w))
                .unwrap_or(0.0);
            // A lower bound, to the measure's rounding floor (~√ε: both are computed from
            // nearly singular matrices there, and an exact measure of 0 is a failed Cholesky).
            assert!(
                lower <= g * (1.0 + 1e-9) + 1e-7,
                "{name}: lower bound {lower:e} above {g:e}"
            );
            // The decision, and the measure an error reports, are the exact measure's.
            assert_eq!(
                format!("{:?}", check_general_position(&u)),
                format!("{:?}", check_general_position_exact(&u)),
                "{name}"
            );
            if lower >= FAST_GENERAL_POSITION_MARGIN * GENERAL_POSITION_TOLERANCE {
                fast += 1;
            } else if name.starts_with("uniform")
                || name.starts_with("grid")
                || name.starts_with("ring")
            {
                panic!(
                    "{name}: the fast path did not decide (lower bound {lower:e}, measure {g:e})"
                );
            }
            // tr M in closed form is the matrix's trace.
            if let Ok(w) = Whitening::of(&u) {
                let mut m = QuarticMoments::default();
                let mut closed = 0.0;
                for p in &u {
                    let a = w.apply(p);
                    m.add(&a);
                    let r2 = a.norm_squared();
                    closed += r2 * (r2 + 6.0) + 2.0;
                }
                let trace = m.normal_matrix().trace();
                assert!(
                    (closed - trace).abs() <= 1e-12 * trace,
                    "{name}: {closed} vs {trace}"
                );
            }
        }
        eprintln!("lower bound decided {fast} of {total} sets");
    }
}
