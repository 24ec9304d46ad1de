//! Input validation shared by every entry point: counts, finiteness, and the conditioning rules
//! that decide, from the data and relative to its spread, whether a configuration determines a
//! pose (an error names what is degenerate; nothing ill-posed is answered with a pose).

use crate::error::{Error, Result};
use crate::homography::normalization::Whitening;
use crate::pose::Candidate;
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
    let Ok(w) = Whitening::of(u) else {
        return 0.0;
    };
    // Moments Σ xⁱyʲ, i + j ≤ 4, of the whitened points.
    let mut m = [[0.0f64; 5]; 5];
    for p in u {
        let a = w.apply(p);
        let (x, y) = (a.x, a.y);
        let (x2, y2) = (x * x, y * y);
        let xp = [1.0, x, x2, x2 * x, x2 * x2];
        let yp = [1.0, y, y2, y2 * y, y2 * y2];
        for i in 0..5 {
            for j in 0..5 - i {
                m[i][j] += xp[i] * yp[j];
            }
        }
    }
    // Blocks of the 9 × 9 normal matrix of the rows [ã, 0, −x·ã], [0, ã, −y·ã] (ã = [x, y, 1]):
    // [[S, 0, −Sx], [0, S, −Sy], [−Sx, −Sy, Sx² + Sy²]] with S·(x, y)-weighted moments of ããᵀ.
    let block = |dx: usize, dy: usize| {
        // Σ xᵈˣ yᵈʸ ããᵀ, entries (i, j) over ã = (x, y, 1).
        let e = [(1usize, 0usize), (0, 1), (0, 0)];
        SMatrix::<f64, 3, 3>::from_fn(|i, j| m[e[i].0 + e[j].0 + dx][e[i].1 + e[j].1 + dy])
    };
    let s = block(0, 0);
    let (sx, sy) = (block(1, 0), block(0, 1));
    let sr = block(2, 0) + block(0, 2);
    let mut m9 = SMatrix::<f64, 9, 9>::zeros();
    m9.fixed_view_mut::<3, 3>(0, 0).copy_from(&s);
    m9.fixed_view_mut::<3, 3>(3, 3).copy_from(&s);
    m9.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-sx));
    m9.fixed_view_mut::<3, 3>(6, 0).copy_from(&(-sx));
    m9.fixed_view_mut::<3, 3>(3, 6).copy_from(&(-sy));
    m9.fixed_view_mut::<3, 3>(6, 3).copy_from(&(-sy));
    m9.fixed_view_mut::<3, 3>(6, 6).copy_from(&sr);
    // Trace-free E (the identity, a scaling of every point, is always in the null space):
    // E = [[e0, e1, e2], [e3, e4, e5], [e6, e7, −e0 − e4]], vec(E) = T·e.
    let mut t = SMatrix::<f64, 9, 8>::zeros();
    for k in 0..8 {
        t[(k, k)] = 1.0;
    }
    t[(8, 0)] = -1.0;
    t[(8, 4)] = -1.0;
    let m8 = t.transpose() * m9 * t;
    let trace = m8.trace();
    let Some(chol) = m8.cholesky() else {
        return 0.0;
    };
    let Some(l_inv) = chol.l().try_inverse() else {
        return 0.0;
    };
    let trace_inv = l_inv.norm_squared();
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
/// coincide; an error when their squares overflow.
pub fn principal_variances(p: &[Vector2<f64>]) -> Result<(f64, f64)> {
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
        return Err(Error::NonFinite {
            what: "object_points (their squares overflow: beyond the representable scale)",
            index: 0,
        });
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
/// degeneracy.
pub fn check_model_conditioning(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<bool> {
    check_general_position(u)?;
    if let ([u0, u1, u2, u3], [q0, q1, q2, q3]) = (u, q) {
        let bound = four_point_error_bound(&[*u0, *u1, *u2, *u3], &[*q0, *q1, *q2, *q3]);
        if bound <= FOUR_POINT_REFUSAL_LIMIT {
            return Ok(bound > FOUR_POINT_ERROR_LIMIT);
        }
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
/// points). Fixed-size, no allocation: one 8 × 8 LU.
pub fn four_point_error_bound(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> f64 {
    use crate::homography::normalization::Normalization;
    let (Ok(nu), Ok(nq)) = (Normalization::of(u), Normalization::of(q)) else {
        return f64::INFINITY;
    };
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut rhs = SMatrix::<f64, 8, 1>::zeros();
    for i in 0..4 {
        let (p, w) = (nu.apply(&u[i]), nq.apply(&q[i]));
        let rx = [p.x, p.y, 1.0, 0.0, 0.0, 0.0, -w.x * p.x, -w.x * p.y];
        let ry = [0.0, 0.0, 0.0, p.x, p.y, 1.0, -w.y * p.x, -w.y * p.y];
        for j in 0..8 {
            a[(2 * i, j)] = rx[j];
            a[(2 * i + 1, j)] = ry[j];
        }
        rhs[2 * i] = w.x;
        rhs[2 * i + 1] = w.y;
    }
    let lu = a.lu();
    let (Some(inv), Some(h)) = (lu.try_inverse(), lu.solve(&rhs)) else {
        return f64::INFINITY;
    };
    let kappa = a.norm() * inv.norm();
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
