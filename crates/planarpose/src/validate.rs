//! Input validation shared by every entry point: counts, finiteness, and the conditioning rules
//! that decide, from the data and relative to its spread, whether a configuration determines a
//! pose (an error names what is degenerate; nothing ill-posed is answered with a pose).

use crate::error::{Error, Result};
use crate::homography::normalization::Whitening;
use crate::pose::{Candidate, Pose};
use nalgebra::{SMatrix, Vector2};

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
        let trace = m8.trace();
        let Some(chol) = m8.cholesky() else {
            return 0.0;
        };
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
        let g = 8.0 / (trace * trace_inv).sqrt();
        if g.is_finite() {
            g.min(1.0)
        } else {
            0.0
        }
    }
}

/// Refuses model points without four points in general position ([`general_position`] below
/// [`GENERAL_POSITION_TOLERANCE`]): no homography, hence no IPPE pose, is defined by them.
pub fn check_general_position(u: &[Vector2<f64>]) -> Result<()> {
    let g = general_position(u);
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
        let bound = four_point_error_bound(&[*u0, *u1, *u2, *u3], &[*q0, *q1, *q2, *q3]);
        if bound <= FOUR_POINT_REFUSAL_LIMIT {
            return Ok(bound > FOUR_POINT_ERROR_LIMIT);
        }
        check_general_position(u)?;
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
