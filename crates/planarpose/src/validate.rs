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

/// Largest predicted relative pose error, from rounding alone, of the four-point homography
/// ([`check_model_conditioning`]).
pub const FOUR_POINT_ERROR_LIMIT: f64 = 1e-10;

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

/// The conditioning rules of the homography-based pose, on canonical model points `u`:
///
/// 1. four points in general position ([`check_general_position`]);
/// 2. with exactly four points, the homography through them has no redundancy and is
///    determined only to about `ε / (a²·√g)` relative, `a = √(λ₂/λ₁)` the aspect ratio of the
///    points' principal spreads and `g` the [`general_position`] measure (an empirical fit on
///    10,000 exact scenes); above [`FOUR_POINT_ERROR_LIMIT`] the quadrilateral is refused as
///    ill-conditioned. Five or more points of the same target are exact (the
///    estimators' polishing passes use the redundancy).
///
/// Both measures are relative to the points' own spread (unit-free) and monotonic in the
/// distance of the worst point from degeneracy.
pub fn check_model_conditioning(u: &[Vector2<f64>]) -> Result<()> {
    let g = general_position(u);
    if g < GENERAL_POSITION_TOLERANCE {
        return Err(Error::NotInGeneralPosition {
            measure: g,
            tolerance: GENERAL_POSITION_TOLERANCE,
        });
    }
    if u.len() == 4 {
        let (l1, l2) = principal_variances(u)?;
        let predicted = f64::EPSILON * l1 / (l2 * g.sqrt());
        if !(predicted <= FOUR_POINT_ERROR_LIMIT) {
            return Err(Error::IllConditioned {
                what: "four points on an elongated or nearly degenerate quadrilateral",
                measure: predicted,
                limit: FOUR_POINT_ERROR_LIMIT,
            });
        }
    }
    Ok(())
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
