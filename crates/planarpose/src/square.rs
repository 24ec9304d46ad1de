//! The fused square-marker kernel, the AR hot path of IPPE (Collins & Bartoli, IJCV 2014, §5.3).
//!
//! Contract: the 4 image corners of a square of side `s` in OpenCV's SOLVEPNP_IPPE_SQUARE order
//! (model corners (−s/2, s/2), (s/2, s/2), (s/2, −s/2), (−s/2, −s/2) on z = 0) → both IPPE
//! candidates with their RMS reprojection errors, best first, in one function on stack values:
//! the square's homography in closed form, `v` and `J` at its centre (Eqs. 13–14 at `u0 = 0`,
//! where `w = 1`), Algorithm 1 ([`ippe::ippe`], Eqs. 22–24), both translations of Eq. 36 and
//! both RMS.
//!
//! Inputs of ordinary scale (`v`, `J` within `ippe::in_range`, the side within [`SIDE_RANGE`]:
//! every real view) take the fast forms — Algorithm 1 unscaled and inline
//! (`ippe::ippe_in_range`: this function's AVX2 build reaches it), the test of J = 0 relative to
//! the data squared — and the others the general forms, with the same results to rounding
//! (tests/square_kernel.rs: the result does not depend on the model unit).
//!
//! Written out rather than composed from the general pipeline (`homography::square`,
//! `ippe::solve_canonical`, `reprojection::score_pair`) because every generic step there costs
//! here: a 3 × 3 product with a constant matrix, loops over model points whose sums are known
//! in closed form (the corners are ±two vectors), candidates scored through slices. The
//! decisions are the general pipeline's, test for test, so results agree to rounding and
//! errors are the same typed errors; the rare near-fronto-parallel view, whose candidates the
//! general pipeline polishes on noise-free data, is handed to it.

use crate::camera::{Camera, WithProjection};
use crate::error::{Error, Result};
use crate::ippe::{self, FRONTO_PARALLEL_TILT};
use crate::pose::{Candidate, Pose, Solution};
use crate::reprojection::Fit;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Sides for which the kernel's fast forms hold (within them no square of a model
/// dimension leaves the normal range); others take the general forms, with the same results
/// to rounding.
pub(crate) const SIDE_RANGE: (f64, f64) = (1e-100, 1e100);

/// The two poses (Algorithm 2's order: R1's first) of the square of side `side` whose corners
/// are seen at the normalised points `q`.
#[inline(always)]
fn poses(q: &[Vector2<f64>; 4], side: f64) -> Result<[Pose; 2]> {
    // A subnormal side (1e-320) has no finite reciprocal: refuse it as a side, not as a
    // degenerate image (homography::square's rule).
    // (Float comparisons with f64::MAX: `is_finite` compiles to integer operations.)
    let inv_s = 1.0 / side;
    if !(side > 0.0 && side <= f64::MAX && inv_s <= f64::MAX) {
        return Err(Error::InvalidSideLength(side));
    }
    let [q0, q1, q2, q3] = *q;
    // The projective map M of the unit square (0,0), (1,0), (1,1), (0,1) onto the quad
    // (Heckbert's closed form, homography::four_point::unit_square_to_quad, its test included).
    let d1 = q1 - q2;
    let d2 = q3 - q2;
    let d3 = q0 - q1 + q2 - q3;
    let den = d1.x * d2.y - d2.x * d1.y;
    // The diagonals g₀, g₁ (Eq. 36 below needs them too).
    let (g0, g1) = (q0 - q2, q1 - q3);
    let (g0_norm2, g1_norm2) = (g0.norm_squared(), g1.norm_squared());
    let extent = g0_norm2.max(g1_norm2);
    if !(den.abs() > 1e-14 * extent) || !den.is_finite() {
        return Err(Error::DegenerateHomography);
    }
    let inv_den = 1.0 / den;
    let g = (d3.x * d2.y - d2.x * d3.y) * inv_den;
    let k = (d1.x * d3.y - d3.x * d1.y) * inv_den;
    // Columns of M: a = (q1 − q0 + g·q1, g), b = (q3 − q0 + k·q3, k), (q0, 1). The model
    // square is the unit square under u = X/s + 1/2, v = 1/2 − Y/s, so H = M·[[1/s, 0, 1/2],
    // [0, −1/s, 1/2], [0, 0, 1]]: its first two columns are a/s and −b/s, its third, the
    // image of the centre, (a + b)/2 + (q0, 1).
    let a = q1 - q0 + q1 * g;
    let b = q3 - q0 + q3 * k;
    let centre = (a + b) * 0.5 + q0;
    let w = 0.5 * g + 0.5 * k + 1.0;
    // homography::with_unit_h33's test: H₃₃ against the centre's image alone (unit-free).
    if !(w.abs() > 1e-14 * centre.x.abs().max(centre.y.abs()).max(w.abs())) {
        return Err(Error::DegenerateHomography);
    }
    let iw = 1.0 / w;
    let sw = inv_s * iw;
    // H/H₃₃: v is its third column (Eq. 13 with w = 1), the perspective row (g, −k)/(s·w).
    let v = centre * iw;
    let (h20, h21) = (g * sw, -k * sw);
    let (c0, c1) = (a * sw, -b * sw);
    if !(v.x.is_finite()
        & v.y.is_finite()
        & h20.is_finite()
        & h21.is_finite()
        & c0.x.is_finite()
        & c0.y.is_finite()
        & c1.x.is_finite()
        & c1.y.is_finite())
    {
        return Err(Error::DegenerateHomography);
    }
    // Eq. 14 at u0 = 0, where w = 1.
    let j = Matrix2::new(
        c0.x - h20 * v.x,
        c1.x - h21 * v.x,
        c0.y - h20 * v.y,
        c1.y - h21 * v.y,
    );
    // solve_canonical's test of J = 0 relative to the data: image spread per model spread
    // (Σ‖uᵢ‖² = 8·(s/2)²).
    // Σ‖qᵢ − q̄‖² from the diagonals and d₃ = q0 − q1 + q2 − q3 (each qᵢ − q̄ is ±gₖ/2 ± d₃/4):
    // differences only, so far from the origin as stable as a centred pass, and not negative.
    let q_spread2 = 0.5 * (g0_norm2 + g1_norm2) + 0.25 * d3.norm_squared();
    let q_mean = (q0 + q1 + q2 + q3) * 0.25;
    let half = 0.5 * side;
    let u_spread2 = 8.0 * half * half;
    let in_range = ippe::in_range(&v, &j) && side >= SIDE_RANGE.0 && side <= SIDE_RANGE.1;
    let refused = if in_range {
        // The same test squared, without its square roots and division: within the ranges
        // no product here over- or underflows (‖J‖² ≤ 1e60, u_spread2 ≥ 2e-200).
        let j_norm2 = j[(0, 0)] * j[(0, 0)]
            + j[(1, 0)] * j[(1, 0)]
            + (j[(0, 1)] * j[(0, 1)] + j[(1, 1)] * j[(1, 1)]);
        !(j_norm2 * u_spread2 > 1e-24 * q_spread2)
    } else {
        let data_scale = (q_spread2 / u_spread2.max(f64::MIN_POSITIVE)).sqrt();
        !(j.norm() > 1e-12 * data_scale)
    };
    if refused || !(q_spread2 > 0.0) {
        return Err(Error::DegenerateHomography);
    }
    // Algorithm 1 inline (this function's AVX2 reaches it); out of range, the scaled form.
    let rot = match ippe::ippe_in_range(&v, &j) {
        Some(rot) => rot,
        None => ippe::ippe_any_scale(&v, &j)?,
    };
    if !(rot.tilt_sine >= FRONTO_PARALLEL_TILT) {
        return fronto_parallel(q, side);
    }
    // Eq. 36 for the square. With e and f the images under R₃₂ of corners 0 and 1, corners 2
    // and 3 map to −e and −f, so the model sums vanish and the normal equations reduce to the
    // diagonals g₀ = q0 − q2, g₁ = q1 − q3 and s_k = qₖ·dₖ − qₖ₊₂·dₖ₊₂ (dᵢ = qᵢ − q̄):
    // t₃ = (e₁₂·g₀ + f₁₂·g₁ − e₃·s₀ − f₃·s₁)/Σ‖dᵢ‖², t₁₂ = (e₃·g₀ + f₃·g₁)/4 + q̄·t₃.
    // s_k = qₖ·(qₖ − q̄) − qₖ₊₂·(qₖ₊₂ − q̄) = gₖ·(qₖ − q̄ + qₖ₊₂).
    let s0 = g0.dot(&(q0 - q_mean + q2));
    let s1 = g1.dot(&(q1 - q_mean + q3));
    let moments = DiagonalMoments {
        g0,
        g1,
        s0,
        s1,
        q_mean,
        inv_spread2: 1.0 / q_spread2,
        half,
    };
    Ok([
        Pose::new(rot.r1, moments.translation(&rot.r1)),
        Pose::new(rot.r2, moments.translation(&rot.r2)),
    ])
}

/// What Eq. 36 needs of the image, shared by both candidates.
struct DiagonalMoments {
    g0: Vector2<f64>,
    g1: Vector2<f64>,
    s0: f64,
    s1: f64,
    q_mean: Vector2<f64>,
    inv_spread2: f64,
    half: f64,
}

impl DiagonalMoments {
    #[inline(always)]
    fn translation(&self, r: &Matrix3<f64>) -> Vector3<f64> {
        let (e, f) = corner_images(r, self.half);
        let (g0, g1) = (self.g0, self.g1);
        let t3 =
            (e.x * g0.x + e.y * g0.y + f.x * g1.x + f.y * g1.y - e.z * self.s0 - f.z * self.s1)
                * self.inv_spread2;
        let t12 = (g0 * e.z + g1 * f.z) * 0.25 + self.q_mean * t3;
        Vector3::new(t12.x, t12.y, t3)
    }
}

/// `R·(−h, h, 0)` and `R·(h, h, 0)`: the rotated corners 0 and 1 (2 and 3 are their negatives).
#[inline(always)]
fn corner_images(r: &Matrix3<f64>, half: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (x, y) = (r.column(0) * half, r.column(1) * half);
    (y - x, y + x)
}

/// The near-fronto-parallel view, where the general pipeline polishes the candidates of
/// noise-free data (`ippe::solve_canonical`): rare, so out of line.
#[cold]
#[inline(never)]
fn fronto_parallel(q: &[Vector2<f64>; 4], side: f64) -> Result<[Pose; 2]> {
    let h = crate::homography::square::homography(q, side)?;
    let u = crate::homography::square::square_corners(side);
    ippe::solve_canonical(&u, q, &h, &Vector2::zeros())
}

/// Both candidates scored on the four corners and sorted, best first. `squared_error(i, X)`:
/// the squared distance of corner `i`'s observation from the projection of the camera-frame
/// point `X` (`X.z ≠ 0`); points not in front follow the crate's one rule (`reprojection::Fit`).
#[inline(always)]
fn score(
    poses: [Pose; 2],
    side: f64,
    squared_error: impl Fn(usize, &Vector3<f64>) -> f64,
) -> Result<Solution> {
    let half = 0.5 * side;
    // Not `poses.map`: an out-of-line helper would lose the caller's AVX2.
    ordered([
        score_one(poses[0], half, &squared_error),
        score_one(poses[1], half, &squared_error),
    ])
}

/// [`score`] through the pinhole `k = (f_x, skew, c_x, f_y, c_y)` against the pixel corners:
/// the eight corners of both candidates in plain arrays, which LLVM turns into 4-wide
/// operations (two vector divisions for the eight `1/z`). Per corner the operations are the
/// closure's of [`score`], in the same order, so the bits are the same (and
/// `square_batch`'s).
#[inline(always)]
fn score_pinhole(
    poses: [Pose; 2],
    side: f64,
    corners: &[[f64; 2]; 4],
    k: [f64; 5],
) -> Result<Solution> {
    let [k00, k01, k02, k11, k12] = k;
    let half = 0.5 * side;
    let (mut x, mut y, mut z) = ([0.0; 8], [0.0; 8], [0.0; 8]);
    for (c, pose) in poses.iter().enumerate() {
        let (e, f) = corner_images(&pose.r, half);
        let t = pose.t;
        for (i, p) in [t + e, t + f, t - e, t - f].iter().enumerate() {
            (x[4 * c + i], y[4 * c + i], z[4 * c + i]) = (p.x, p.y, p.z);
        }
    }
    let mut err = [0.0; 8];
    for l in 0..8 {
        let iz = 1.0 / z[l];
        let (px, py) = (x[l] * iz, y[l] * iz);
        let dx = k00 * px + k01 * py + k02 - corners[l % 4][0];
        let dy = k11 * py + k12 - corners[l % 4][1];
        err[l] = dx * dx + dy * dy;
    }
    let candidate = |c: usize| {
        let mut fit = Fit::EMPTY;
        for l in 4 * c..4 * c + 4 {
            fit.add_computed(&Vector3::new(x[l], y[l], z[l]), err[l]);
        }
        finish(poses[c], &fit)
    };
    ordered([candidate(0), candidate(1)])
}

/// The two scored candidates, checked finite and sorted, best first.
#[inline(always)]
fn ordered(candidates: [Candidate; 2]) -> Result<Solution> {
    // validate::check_finite's test inline (NaN and ±inf propagate through a sum); the call
    // only to name the error.
    for c in &candidates {
        let sum: f64 = c.pose.r.iter().chain(c.pose.t.iter()).sum::<f64>() + c.rms;
        if !sum.is_finite() {
            crate::validate::check_finite(c)?;
        }
    }
    let [a, b] = candidates;
    Ok(Solution {
        // Stable: equal errors keep Algorithm 2's order.
        candidates: if b.rms < a.rms { [b, a] } else { [a, b] },
        plane_deviation: 0.0,
    })
}

/// One candidate of [`score`].
#[inline(always)]
fn score_one(
    pose: Pose,
    half: f64,
    squared_error: &impl Fn(usize, &Vector3<f64>) -> f64,
) -> Candidate {
    let (e, f) = corner_images(&pose.r, half);
    let t = pose.t;
    let corners = [t + e, t + f, t - e, t - f];
    let mut fit = Fit::EMPTY;
    for (i, x) in corners.iter().enumerate() {
        // Evaluated before the call, not in it: a closure the optimiser outlines would lose the
        // caller's AVX2. At z = 0 the value is not finite and Fit ignores it.
        let e = squared_error(i, x);
        fit.add(x, || e);
    }
    finish(pose, &fit)
}

/// The candidate of `pose` whose four corners' squared errors `fit` holds.
#[inline(always)]
fn finish(pose: Pose, fit: &Fit) -> Candidate {
    let rms = (fit.sse() * 0.25).sqrt();
    Candidate {
        pose,
        rms: if rms.is_nan() { f64::INFINITY } else { rms },
        in_front: fit.in_front,
    }
}

/// `solve_square` in pixels: the corners through `camera`, RMS in pixels.
#[inline]
pub fn solve_pixels(corners: &[[f64; 2]; 4], side: f64, camera: &Camera) -> Result<Solution> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above, cached by std).
        return unsafe { solve_pixels_avx2(corners, side, camera) };
    }
    solve_pixels_portable(corners, side, camera)
}

/// [`solve_pixels`] compiled for AVX2: three-operand instructions drop SSE2's register copies
/// (scalar code too). Rust never contracts `a·b + c` into an FMA, so the results are bit for
/// bit the portable build's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn solve_pixels_avx2(
    corners: &[[f64; 2]; 4],
    side: f64,
    camera: &Camera,
) -> Result<Solution> {
    solve_pixels_portable(corners, side, camera)
}

#[inline(always)]
fn solve_pixels_portable(corners: &[[f64; 2]; 4], side: f64, camera: &Camera) -> Result<Solution> {
    // One branch for the eight coordinates (`&`, not `&&`: vector compares), and
    // validate::check_finite_rows only to name the error.
    let finite = corners
        .iter()
        .flatten()
        .fold(true, |all, x| all & (x.abs() <= f64::MAX));
    if !finite {
        crate::validate::check_finite_rows("corners", corners)?;
    }
    if camera.distortion.is_zero() {
        let mut q = [Vector2::zeros(); 4];
        for (i, p) in corners.iter().enumerate() {
            q[i] = camera.normalize(Vector2::new(p[0], p[1]), i)?;
        }
        let k = &camera.k;
        let (k00, k01, k02, k11, k12) = (k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]);
        return score_pinhole(poses(&q, side)?, side, corners, [k00, k01, k02, k11, k12]);
    }
    let q = camera.normalize_array(corners)?;
    let poses = poses(&q, side)?;
    /// Scoring with the projection monomorphised for the camera's lens model.
    struct Scorer<'a> {
        poses: [Pose; 2],
        side: f64,
        corners: &'a [[f64; 2]; 4],
    }
    impl WithProjection for Scorer<'_> {
        type Output = Result<Solution>;
        #[inline(always)]
        fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> Result<Solution> {
            let corners = self.corners;
            score(self.poses, self.side, |i, x| {
                (project(x) - Vector2::new(corners[i][0], corners[i][1])).norm_squared()
            })
        }
    }
    camera.with_projection(Scorer {
        poses,
        side,
        corners,
    })
}

/// `solve_square_normalized`: corners in undistorted normalised coordinates, RMS in
/// normalised units.
#[inline]
pub fn solve_normalized(corners: &[[f64; 2]; 4], side: f64) -> Result<Solution> {
    crate::validate::check_finite_rows("corners", corners)?;
    let q = corners.map(|p| Vector2::new(p[0], p[1]));
    score(poses(&q, side)?, side, |i, x| {
        let iz = 1.0 / x.z;
        (Vector2::new(x.x * iz, x.y * iz) - q[i]).norm_squared()
    })
}
