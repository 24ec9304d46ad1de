//! Pinhole intrinsics and the lens models: OpenCV's (4, 5, 8, 12 or 14 coefficients: radial
//! polynomial or rational, tangential, thin prism, tilted sensor; `cv2.projectPoints`) and
//! `cv2.fisheye`'s (Kannala & Brandt, "A generic camera model and calibration method for
//! conventional, wide-angle, and fish-eye lenses", IEEE TPAMI 28(8), 2006, with 4 coefficients:
//! `θ_d = θ·(1 + k1·θ² + k2·θ⁴ + k3·θ⁶ + k4·θ⁸)`).
//!
//! Pixels → normalised coordinates happens here, once, before any solver runs; the solvers work
//! in undistorted normalised coordinates only.
//!
//! Undistortion is Newton's method on the forward model with its analytic Jacobian, started from
//! the series inverse of the radial function and stopped as soon as the forward model reproduces
//! the input to rounding (two steps and the check for ordinary lenses). `normalize_all` runs it
//! on 8 points in lockstep, branch-free and in structure-of-arrays form so that it vectorises
//! (an AVX2 copy is chosen at run time; its results are bit for bit the portable ones), and
//! hands any point that lockstep pass does not settle to the one-point path. Where the model is not one to
//! one — beyond its fold-over radius, where `r ↦ r·R(r²)` (fisheye: `θ ↦ θ_d(θ)`) stops
//! increasing or `R` has a pole, or where the Jacobian determinant is not positive — a point is
//! an error, never a preimage on the wrong sheet. The fold-over radius and every other
//! per-camera constant are computed once in the constructor, and each coefficient group
//! (polynomial radial + tangential; rational + thin prism + tilt; fisheye) has its own
//! monomorphised kernel. Hand-written rather than taken from a crate: none implements OpenCV's
//! models with their analytic Jacobians, and this is the hot path of every calibrated solve.

use crate::error::{Error, Result};
use crate::poly::poly_mul;
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};
use std::f64::consts::FRAC_PI_2;

/// A lens model and its coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum LensModel {
    /// No distortion: normalised coordinates are `K⁻¹·pixel`.
    Pinhole,
    /// OpenCV's model (`cv2.projectPoints`, `cv2.undistortPoints`), coefficients in OpenCV's
    /// order `k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 τx τy`, zero-padded.
    OpenCv([f64; 14]),
    /// `cv2.fisheye`'s model, `k1 k2 k3 k4`.
    Fisheye([f64; 4]),
}

/// Lens distortion: the map from undistorted to distorted normalised coordinates and its
/// inverse. Built by [`Distortion::from_slice`] (OpenCV's model) or [`Distortion::fisheye`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distortion {
    /// OpenCV's 14 coefficients (all zero for the pinhole and fisheye models).
    coeffs: [f64; 14],
    kernel: Kernel,
}

/// The specialised evaluator for a coefficient group, with its per-camera constants.
// Inline rather than boxed: the camera is `Copy` and read per point, and its size is no cost.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kernel {
    None,
    /// Only `k1 k2 p1 p2 k3` (OpenCV's 4- and 5-coefficient models): no division in the map.
    Polynomial(Polynomial),
    /// Any OpenCV coefficients; the tilt when τx or τy is non-zero.
    Full(Rational, Option<Tilt>),
    Fisheye(Fisheye),
}

impl Default for Distortion {
    fn default() -> Self {
        Distortion {
            coeffs: [0.0; 14],
            kernel: Kernel::None,
        }
    }
}

impl Distortion {
    /// OpenCV's model from a coefficient vector of length 0, 4, 5, 8, 12 or 14.
    pub fn from_slice(d: &[f64]) -> Result<Self> {
        if !matches!(d.len(), 0 | 4 | 5 | 8 | 12 | 14) {
            return Err(Error::InvalidDistortion { len: d.len() });
        }
        if let Some(index) = d.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "dist_coeffs",
                index,
            });
        }
        let mut coeffs = [0.0; 14];
        coeffs[..d.len()].copy_from_slice(d);
        let kernel = if coeffs.iter().all(|&c| c == 0.0) {
            Kernel::None
        } else if coeffs[5..].iter().all(|&c| c == 0.0) {
            Kernel::Polynomial(Polynomial::new(&coeffs))
        } else {
            let tilt = if coeffs[12] != 0.0 || coeffs[13] != 0.0 {
                Some(
                    Tilt::new(coeffs[12], coeffs[13])
                        .ok_or(Error::InvalidDistortion { len: d.len() })?,
                )
            } else {
                None
            };
            Kernel::Full(Rational::new(&coeffs), tilt)
        };
        Ok(Distortion { coeffs, kernel })
    }

    /// `cv2.fisheye`'s model with coefficients `k1 k2 k3 k4`. All zero is the equidistant
    /// projection `θ_d = θ`, not the pinhole.
    pub fn fisheye(k: [f64; 4]) -> Result<Self> {
        if let Some(index) = k.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "dist_coeffs",
                index,
            });
        }
        Ok(Distortion {
            coeffs: [0.0; 14],
            kernel: Kernel::Fisheye(Fisheye::new(k)),
        })
    }

    /// The lens model and its coefficients.
    pub fn model(&self) -> LensModel {
        match &self.kernel {
            Kernel::None => LensModel::Pinhole,
            Kernel::Fisheye(f) => LensModel::Fisheye(f.k),
            Kernel::Polynomial(_) | Kernel::Full(..) => LensModel::OpenCv(self.coeffs),
        }
    }

    /// OpenCV's 14 coefficients, zero-padded (all zero for the pinhole and fisheye models; see
    /// [`Distortion::model`]).
    pub fn coefficients(&self) -> &[f64; 14] {
        &self.coeffs
    }

    /// True for the pinhole model (no distortion): normalisation is `K⁻¹` alone.
    pub fn is_zero(&self) -> bool {
        matches!(self.kernel, Kernel::None)
    }

    /// The largest undistorted normalised radius `√(x² + y²)` the model can be inverted at: its
    /// fold-over radius (infinite when the radial map increases everywhere). OpenCV's model: the
    /// first positive zero of `d(r·R(r²))/dr` or of R's denominator (tangential, thin-prism and
    /// tilt terms can fold the map a little earlier, which undistortion detects by the Jacobian
    /// determinant); fisheye: `tan θ_max` with `θ_max` the first zero of `dθ_d/dθ`, at most π/2.
    pub fn max_undistorted_radius(&self) -> f64 {
        match &self.kernel {
            Kernel::None => f64::INFINITY,
            Kernel::Polynomial(m) => m.radial.s_limit.sqrt(),
            Kernel::Full(m, _) => m.radial.s_limit.sqrt(),
            Kernel::Fisheye(f) => {
                if f.theta_max < FRAC_PI_2 {
                    f.theta_max.tan()
                } else {
                    f64::INFINITY
                }
            }
        }
    }

    /// Applies the distortion to an undistorted normalised point `(x, y)`.
    #[inline(always)]
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        // The common groups inline into the caller's loop; the heavier ones are a call, so that
        // callers stay small enough to be inlined themselves.
        match &self.kernel {
            Kernel::None => p,
            Kernel::Polynomial(m) => m.map(p),
            _ => self.distort_out_of_line(p),
        }
    }

    #[inline(never)]
    fn distort_out_of_line(&self, p: Vector2<f64>) -> Vector2<f64> {
        match &self.kernel {
            Kernel::None => p,
            Kernel::Polynomial(m) => m.map(p),
            Kernel::Full(m, None) => m.map(p),
            Kernel::Full(m, Some(t)) => t.apply(m.map(p)),
            Kernel::Fisheye(f) => f.map(p),
        }
    }

    /// [`Distortion::distort`] and its Jacobian `∂distorted/∂p` (analytic, every coefficient).
    #[inline]
    pub fn distort_with_jacobian(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        match &self.kernel {
            Kernel::None => (p, Matrix2::identity()),
            Kernel::Polynomial(m) => m.map_with_jacobian(p),
            Kernel::Full(m, None) => m.map_with_jacobian(p),
            Kernel::Full(m, Some(t)) => {
                let (q, j) = m.map_with_jacobian(p);
                let (d, jt) = t.apply_with_jacobian(q);
                (d, jt * j)
            }
            Kernel::Fisheye(f) => f.map_with_jacobian(p),
        }
    }

    /// Inverts [`Distortion::distort`] at the distorted normalised point `pd`: the undistorted
    /// point whose distortion reproduces `pd` to rounding (a few ulps of `1 + |pd|`), or
    /// [`Error::UndistortionFailed`] naming `index` where the model has no such preimage on its
    /// one-to-one sheet (beyond the fold-over radius; fisheye: at or beyond 90° off axis).
    #[inline(always)]
    pub fn undistort(&self, pd: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        // The pinhole inline; the iterations out of line, so that a caller's loop (a marker's
        // four corners) stays small and the pinhole path costs nothing.
        match &self.kernel {
            Kernel::None => Ok(pd),
            _ => self.undistort_out_of_line(pd, index),
        }
    }

    #[inline(never)]
    fn undistort_out_of_line(&self, pd: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        match &self.kernel {
            Kernel::None => Ok(pd),
            Kernel::Polynomial(m) => invert(m, pd, index),
            Kernel::Full(m, None) => invert(m, pd, index),
            Kernel::Full(m, Some(t)) => match t.undo(pd) {
                Some(q) => invert(m, q, index),
                None => Err(Error::UndistortionFailed { index }),
            },
            Kernel::Fisheye(f) => f.invert(pd, index),
        }
    }
}

/// An OpenCV distortion map of the plane before the tilt, with what Newton's method needs.
trait PlaneMap {
    fn map(&self, p: Vector2<f64>) -> Vector2<f64>;
    /// `∂map/∂p`. Written to share its subexpressions with [`PlaneMap::map`] at the same point,
    /// which the optimiser then computes once.
    fn jacobian(&self, p: Vector2<f64>) -> Matrix2<f64>;
    /// The tangential (and thin-prism) terms at `(x, y)`, `s = x² + y²`.
    fn non_radial(&self, x: f64, y: f64, s: f64) -> Vector2<f64>;
    /// The radial function's per-camera constants.
    fn radial(&self) -> &RadialInverse;

    /// A first guess of the preimage of `t`: the non-radial terms removed at `t`, then the
    /// radial function undone by its series inverse.
    #[inline(always)]
    fn start(&self, t: Vector2<f64>) -> Vector2<f64> {
        let u = t - self.non_radial(t.x, t.y, t.norm_squared());
        let s = u.norm_squared();
        let r = self.radial();
        u * (1.0 + s * (r.i1 + s * r.i2))
    }

    /// Squared undistorted radius of the fold-over: preimages lie strictly inside.
    #[inline(always)]
    fn s_limit(&self) -> f64 {
        self.radial().s_limit
    }

    #[inline(always)]
    fn map_with_jacobian(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        (self.map(p), self.jacobian(p))
    }
}

/// Newton steps allowed. Ordinary lenses converge in 2–3 from the series start; a point within
/// 10⁻⁶ of the fold-over radius, where the Jacobian is nearly singular, may take a dozen or so.
const MAX_NEWTON_STEPS: usize = 40;

/// The preimage of `t` under `m` inside its fold-over radius, by Newton's method with the
/// analytic Jacobian, each step shortened if it would leave the one-to-one disc. Accepted when
/// the forward model reproduces `t` to 4 ulps of `1 + |t|` (or, where large coefficients make
/// the model's own evaluation coarser, when the step is at rounding level and the residual
/// within 16 times that) and the Jacobian determinant is positive.
#[inline(always)]
fn invert<M: PlaneMap>(m: &M, t: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
    const EPS2: f64 = f64::EPSILON * f64::EPSILON;
    let fail = Err(Error::UndistortionFailed { index });
    // Squared tolerances: no square roots and no NaN-aware max in the loop.
    let tol2 = 16.0 * EPS2 * (1.0 + t.norm_squared());
    let limit = m.s_limit();
    let mut p = m.start(t);
    if !(p.norm_squared() < limit) {
        // The series start can overshoot a close fold: begin inside the one-to-one disc.
        p *= 0.9 * (limit / p.norm_squared()).sqrt();
    }
    // Determinant of the last Jacobian, taken within one rounding-level step of the answer.
    let mut det = f64::NAN;
    for _ in 0..MAX_NEWTON_STEPS {
        let e = m.map(p) - t;
        let residual2 = e.norm_squared();
        if residual2 <= tol2 {
            if det.is_nan() {
                // Converged at the start: no Jacobian was needed until now.
                let j = m.jacobian(p);
                det = j.m11 * j.m22 - j.m12 * j.m21;
            }
            // A preimage where the map folds (det ≤ 0) is not the physical one.
            return if det > 0.0 { Ok(p) } else { fail };
        }
        let j = m.jacobian(p);
        det = j.m11 * j.m22 - j.m12 * j.m21;
        // Inside the fold-over radius the radial part has det > 0; only non-radial terms near
        // the fold can make it vanish or turn negative, and there is no one-to-one preimage.
        if !(det > 0.0) {
            return fail;
        }
        let inv = 1.0 / det;
        let mut step = Vector2::new(
            (j.m22 * e.x - j.m12 * e.y) * inv,
            (j.m11 * e.y - j.m21 * e.x) * inv,
        );
        let mut next = p - step;
        // Stay strictly inside the fold-over radius, where the map is one to one (a NaN step
        // fails this test too and ends here).
        let mut halvings = 0;
        while !(next.norm_squared() < limit) {
            halvings += 1;
            if halvings > 60 {
                return fail;
            }
            step *= 0.5;
            next = p - step;
        }
        if step.norm_squared() <= 4.0 * EPS2 * (1.0 + p.norm_squared()) {
            // The step is at rounding level: the forward model cannot be evaluated more
            // exactly than its residual here (large coefficients), which must still be tiny.
            return if residual2 <= 256.0 * tol2 {
                Ok(p)
            } else {
                fail
            };
        }
        p = next;
    }
    fail
}

/// Points undistorted in lockstep by [`invert_lanes`]: independent dependency chains for the
/// CPU to overlap (one point's Newton iteration is a long serial chain with a division).
const LANES: usize = 8;
/// From this many leftover points on, a padded lockstep pass costs less than the one-point
/// path for each (about 800 AVX2 instructions for the pass against 300–400 a point).
const LANES_WORTH_PADDING: usize = 3;
/// A remainder of at most this many points takes a pass half as wide (a marker's four corners:
/// half the instructions of an 8-lane pass with four lanes of padding).
const SMALL_LANES: usize = 4;
/// Newton steps of the lockstep pass: from the series start ordinary lenses reach rounding in
/// two, so the pass takes them without a test in between (no branch to mispredict).
const LANE_STEPS: usize = 2;

/// [`invert`] for `N` targets at once ([`LANES`], or [`SMALL_LANES`] for a few points), without
/// branches; each lane's arithmetic is the same whatever `N`, so are its bits: [`LANE_STEPS`] Newton steps
/// from the series start, then the residual test. A lane is settled only if every iterate
/// stayed inside the fold-over radius with a positive Jacobian determinant and the forward
/// model reproduces its target to [`invert`]'s tolerance — exactly what [`invert`] accepts;
/// unsettled lanes are for the caller to redo with [`invert`].
// Structure of arrays (one array per coordinate, lane-indexed loops over straight-line code)
// so that the optimiser vectorises across the lanes rather than shuffling within a point.
#[inline(always)]
fn invert_lanes<M: PlaneMap, const N: usize>(
    m: &M,
    t: &[Vector2<f64>; N],
) -> ([Vector2<f64>; N], [bool; N]) {
    const EPS2: f64 = f64::EPSILON * f64::EPSILON;
    let limit = m.s_limit();
    let tx = t.map(|v| v.x);
    let ty = t.map(|v| v.y);
    let (mut x, mut y) = ([0.0; N], [0.0; N]);
    // The tests a lane failed, counted as a number rather than a flag (flags kept the loops
    // out of the vector registers); a NaN fails every test.
    let mut misses = [0.0f64; N];
    let miss = |ok: bool| if ok { 0.0 } else { 1.0 };
    for l in 0..N {
        let p = m.start(Vector2::new(tx[l], ty[l]));
        (x[l], y[l]) = (p.x, p.y);
        misses[l] = miss(x[l] * x[l] + y[l] * y[l] < limit);
    }
    for _ in 0..LANE_STEPS {
        for l in 0..N {
            let p = Vector2::new(x[l], y[l]);
            let f = m.map(p);
            let j = m.jacobian(p);
            let (ex, ey) = (f.x - tx[l], f.y - ty[l]);
            let det = j.m11 * j.m22 - j.m12 * j.m21;
            let inv = 1.0 / det;
            let nx = x[l] - (j.m22 * ex - j.m12 * ey) * inv;
            let ny = y[l] - (j.m11 * ey - j.m21 * ex) * inv;
            misses[l] += miss(det > 0.0) + miss(nx * nx + ny * ny < limit);
            (x[l], y[l]) = (nx, ny);
        }
    }
    for l in 0..N {
        let f = m.map(Vector2::new(x[l], y[l]));
        let (ex, ey) = (f.x - tx[l], f.y - ty[l]);
        let tol2 = 16.0 * EPS2 * (1.0 + tx[l] * tx[l] + ty[l] * ty[l]);
        misses[l] += miss(ex * ex + ey * ey <= tol2);
    }
    (
        std::array::from_fn(|l| Vector2::new(x[l], y[l])),
        std::array::from_fn(|l| misses[l] == 0.0),
    )
}

/// OpenCV's 4- and 5-coefficient model: `R = 1 + k1·s + k2·s² + k3·s³` with `s = x² + y²`,
/// `x_d = x·R + 2·p1·x·y + p2·(s + 2x²)`, `y_d = y·R + p1·(s + 2y²) + 2·p2·x·y`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Polynomial {
    k1: f64,
    k2: f64,
    k3: f64,
    p1: f64,
    p2: f64,
    radial: RadialInverse,
}

/// What inverting an OpenCV radial function needs, computed once per camera.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RadialInverse {
    /// Squared undistorted radius of the fold-over (infinite when there is none).
    s_limit: f64,
    /// Series inverse of the radial map: `r ≈ r_d·(1 + i1·r_d² + i2·r_d⁴)`.
    i1: f64,
    i2: f64,
}

impl RadialInverse {
    /// For `R = (1 + k1·s + k2·s² + k3·s³) / (1 + k4·s + k5·s² + k6·s³)`.
    fn new(k123: [f64; 3], k456: [f64; 3]) -> Self {
        let (i1, i2) = radial_series_inverse(k123[0], k456[0], k123[1], k456[1]);
        RadialInverse {
            s_limit: opencv_fold_limit(&k123, &k456),
            i1,
            i2,
        }
    }
}

impl Polynomial {
    fn new(c: &[f64; 14]) -> Self {
        let (k1, k2, p1, p2, k3) = (c[0], c[1], c[2], c[3], c[4]);
        Polynomial {
            k1,
            k2,
            k3,
            p1,
            p2,
            radial: RadialInverse::new([k1, k2, k3], [0.0; 3]),
        }
    }

    #[inline(always)]
    fn tangential(&self, x: f64, y: f64, s: f64) -> Vector2<f64> {
        let xy2 = 2.0 * x * y;
        Vector2::new(
            self.p1 * xy2 + self.p2 * (s + 2.0 * x * x),
            self.p1 * (s + 2.0 * y * y) + self.p2 * xy2,
        )
    }
}

impl PlaneMap for Polynomial {
    #[inline(always)]
    fn non_radial(&self, x: f64, y: f64, s: f64) -> Vector2<f64> {
        self.tangential(x, y, s)
    }

    #[inline(always)]
    fn map(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (p.x, p.y);
        let s = x * x + y * y;
        let radial = 1.0 + s * (self.k1 + s * (self.k2 + s * self.k3));
        p * radial + self.tangential(x, y, s)
    }

    #[inline(always)]
    fn jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (p.x, p.y);
        let s = x * x + y * y;
        let radial = 1.0 + s * (self.k1 + s * (self.k2 + s * self.k3));
        // dR/ds; ∂s/∂x = 2x.
        let dr = self.k1 + s * (2.0 * self.k2 + 3.0 * self.k3 * s);
        let (p1, p2) = (self.p1, self.p2);
        // The tangential terms have a symmetric Jacobian, like the radial ones.
        let jxy = 2.0 * (x * y * dr + p1 * x + p2 * y);
        let jxx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
        let jyy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
        Matrix2::new(jxx, jxy, jxy, jyy)
    }

    #[inline(always)]
    fn radial(&self) -> &RadialInverse {
        &self.radial
    }
}

/// OpenCV's full model before the tilt: `R = (1 + k1·s + k2·s² + k3·s³) / (1 + k4·s + k5·s² +
/// k6·s³)`, tangential `p1 p2`, thin prism `x_d += s1·s + s2·s²`, `y_d += s3·s + s4·s²`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rational {
    /// `k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4` (OpenCV's order).
    c: [f64; 12],
    radial: RadialInverse,
}

impl Rational {
    fn new(c: &[f64; 14]) -> Self {
        let mut k = [0.0; 12];
        k.copy_from_slice(&c[..12]);
        Rational {
            c: k,
            radial: RadialInverse::new([c[0], c[1], c[4]], [c[5], c[6], c[7]]),
        }
    }

    #[inline(always)]
    fn tangential_and_prism(&self, x: f64, y: f64, s: f64) -> Vector2<f64> {
        let c = &self.c;
        let xy2 = 2.0 * x * y;
        Vector2::new(
            c[2] * xy2 + c[3] * (s + 2.0 * x * x) + s * (c[8] + s * c[9]),
            c[2] * (s + 2.0 * y * y) + c[3] * xy2 + s * (c[10] + s * c[11]),
        )
    }
}

impl PlaneMap for Rational {
    #[inline(always)]
    fn non_radial(&self, x: f64, y: f64, s: f64) -> Vector2<f64> {
        self.tangential_and_prism(x, y, s)
    }

    #[inline(always)]
    fn map(&self, p: Vector2<f64>) -> Vector2<f64> {
        let c = &self.c;
        let (x, y) = (p.x, p.y);
        let s = x * x + y * y;
        let num = 1.0 + s * (c[0] + s * (c[1] + s * c[4]));
        let den = 1.0 + s * (c[5] + s * (c[6] + s * c[7]));
        p * (num / den) + self.tangential_and_prism(x, y, s)
    }

    #[inline(always)]
    fn jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        let c = &self.c;
        let (x, y) = (p.x, p.y);
        let s = x * x + y * y;
        let num = 1.0 + s * (c[0] + s * (c[1] + s * c[4]));
        let den = 1.0 + s * (c[5] + s * (c[6] + s * c[7]));
        let dnum = c[0] + s * (2.0 * c[1] + 3.0 * c[4] * s);
        let dden = c[5] + s * (2.0 * c[6] + 3.0 * c[7] * s);
        let radial = num / den;
        // dR/ds of R = num/den.
        let dr = (dnum - radial * dden) / den;
        // d(prism)/ds of each coordinate.
        let dpx = c[8] + 2.0 * c[9] * s;
        let dpy = c[10] + 2.0 * c[11] * s;
        let (p1, p2) = (c[2], c[3]);
        let sym = 2.0 * (x * y * dr + p1 * x + p2 * y);
        let jxx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x + 2.0 * x * dpx;
        let jxy = sym + 2.0 * y * dpx;
        let jyx = sym + 2.0 * x * dpy;
        let jyy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x + 2.0 * y * dpy;
        Matrix2::new(jxx, jxy, jyx, jyy)
    }

    #[inline(always)]
    fn radial(&self) -> &RadialInverse {
        &self.radial
    }
}

/// Coefficients `(i1, i2)` of the series inverse `r = r_d·(1 + i1·r_d² + i2·r_d⁴ + O(r_d⁶))` of
/// the radial map `r_d = r·(1 + k1·s + k2·s² + …)/(1 + k4·s + k5·s² + …)`, `s = r²`.
fn radial_series_inverse(k1: f64, k4: f64, k2: f64, k5: f64) -> (f64, f64) {
    // R(s) = 1 + c1·s + c2·s² + O(s³); r_d = r·R(r²) inverts to r = r_d·(1 − c1·s_d +
    // (3c1² − c2)·s_d² + …).
    let c1 = k1 - k4;
    let c2 = k2 - k5 - k4 * c1;
    (-c1, 3.0 * c1 * c1 - c2)
}

/// Squared radius where OpenCV's radial map `r ↦ r·a(s)/b(s)` stops being one to one, with
/// `s = r²`, `a = 1 + k1·s + k2·s² + k3·s³` and `b = 1 + k4·s + k5·s² + k6·s³`: the first positive
/// zero of its derivative's numerator `q = (a + 2s·a')·b − 2s·a·b'` or of the denominator `b`;
/// infinite when neither has one.
fn opencv_fold_limit(k123: &[f64; 3], k456: &[f64; 3]) -> f64 {
    // The root search costs ~10⁴ instructions for the rational model, and a caller passing K
    // and coefficients per call (not a Camera) builds the same camera again and again: the
    // last result of each thread is kept (a pure function of the six coefficients; the NaN
    // initial key never matches).
    thread_local! {
        static LAST: std::cell::Cell<([f64; 6], f64)> =
            const { std::cell::Cell::new(([f64::NAN; 6], 0.0)) };
    }
    let key = [k123[0], k123[1], k123[2], k456[0], k456[1], k456[2]];
    if let Some(s) = LAST.with(|c| {
        let (k, s) = c.get();
        (k == key).then_some(s)
    }) {
        return s;
    }
    let s = opencv_fold_limit_uncached(k123, k456);
    LAST.with(|c| c.set((key, s)));
    s
}

/// [`opencv_fold_limit`] without the cache.
fn opencv_fold_limit_uncached(k123: &[f64; 3], k456: &[f64; 3]) -> f64 {
    let [k1, k2, k3] = *k123;
    let [k4, k5, k6] = *k456;
    let a = [1.0, k1, k2, k3];
    let b = [1.0, k4, k5, k6];
    let a_term = [1.0, 3.0 * k1, 5.0 * k2, 7.0 * k3];
    let b_term = [0.0, 2.0 * k4, 4.0 * k5, 6.0 * k6];
    let (mut q, mut q2) = ([0.0; 7], [0.0; 7]);
    poly_mul(&a_term, &b, &mut q);
    poly_mul(&a, &b_term, &mut q2);
    for (x, y) in q.iter_mut().zip(q2) {
        *x -= y;
    }
    first_positive_root(&q).min(first_positive_root(&b))
}

/// Beyond this squared radius (r = 10⁶, 0.00006° short of 90° off axis) the fold-over search
/// stops: a model whose first fold might lie further out is taken to fold there.
const S_SEARCH_CAP: f64 = 1e12;

/// The smallest positive real root of `p` (lowest coefficient first, `p(0) > 0`, degree ≤
/// [`MAX_DEGREE`]), or infinity when it has none.
fn first_positive_root(p: &[f64]) -> f64 {
    // Descartes' rule of signs: with p(0) > 0 and no negative coefficient there is no positive
    // root (the usual pincushion case costs nothing).
    if p.iter().all(|&c| c >= 0.0) {
        return f64::INFINITY;
    }
    let d = degree(p);
    // Cauchy's bound: every root has modulus below 1 + max |p_i / p_d|.
    let cauchy = 1.0 + p[..d].iter().fold(0.0f64, |m, c| m.max((c / p[d]).abs()));
    let hi = cauchy.min(S_SEARCH_CAP);
    let mut roots = [0.0; MAX_DEGREE];
    if roots_between(p, 0.0, hi, &mut roots) > 0 {
        roots[0]
    } else if hi < cauchy {
        hi
    } else {
        f64::INFINITY
    }
}

/// Largest degree [`roots_between`] handles: the rational model's fold polynomial has degree 6.
const MAX_DEGREE: usize = 6;

/// Degree of `p` once exact zeros at the top are dropped.
fn degree(p: &[f64]) -> usize {
    p.iter().rposition(|&c| c != 0.0).unwrap_or(0)
}

/// `p(x)` by Horner's rule (lowest coefficient first).
#[inline]
fn horner(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// The real roots of `p` (lowest coefficient first, degree ≤ [`MAX_DEGREE`]) in the open
/// interval `(lo, hi)`, ascending, into `out`; returns how many. Each root is isolated between
/// consecutive roots of `p'` (found the same way), where `p` is monotonic, and refined there by
/// the Illinois method; a root at a critical point (a touch of zero) counts once.
///
/// Allocation-free and a few hundred flops, unlike the companion-matrix eigenvalues of
/// `methods::support::real_roots`, because it runs in every camera constructor and Python
/// builds a camera per call.
fn roots_between(p: &[f64], lo: f64, hi: f64, out: &mut [f64; MAX_DEGREE]) -> usize {
    roots_to(p, lo, hi, 4.0 * f64::EPSILON, out)
}

/// [`roots_between`] refined to the relative resolution `tol`. The derivatives' roots only
/// bracket the monotonic pieces, where a position error δ changes the value at the piece's end
/// by O(δ²): they are refined to 1e-10 only, which saves half the work.
fn roots_to(p: &[f64], lo: f64, hi: f64, tol: f64, out: &mut [f64; MAX_DEGREE]) -> usize {
    let d = degree(p);
    let p = &p[..=d];
    match d {
        0 => 0,
        1 => {
            let r = -p[0] / p[1];
            out[0] = r;
            usize::from(r > lo && r < hi)
        }
        2 => {
            let (c, b, a) = (p[0], p[1], p[2]);
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                return 0;
            }
            // No cancellation between −b and ±√disc.
            let q = -0.5 * (b + disc.sqrt().copysign(b));
            let (mut r0, mut r1) = (q / a, if q != 0.0 { c / q } else { q / a });
            if r0 > r1 {
                std::mem::swap(&mut r0, &mut r1);
            }
            let mut n = 0;
            for r in [r0, r1] {
                if r > lo && r < hi && (n == 0 || r != out[0]) {
                    out[n] = r;
                    n += 1;
                }
            }
            n
        }
        _ => {
            let mut dp = [0.0; MAX_DEGREE];
            for i in 1..=d {
                dp[i - 1] = i as f64 * p[i];
            }
            let mut critical = [0.0; MAX_DEGREE];
            let nc = roots_to(&dp[..d], lo, hi, 1e-10, &mut critical);
            let mut n = 0;
            let (mut a, mut fa) = (lo, horner(p, lo));
            // The ends of the monotonic pieces: the critical points, then `hi`.
            let ends = critical[..nc]
                .iter()
                .map(|&c| (c, true))
                .chain([(hi, false)]);
            for (b, is_critical) in ends {
                let fb = horner(p, b);
                if is_critical && fb == 0.0 {
                    out[n] = b;
                    n += 1;
                } else if fa != 0.0 && fb != 0.0 && (fa < 0.0) != (fb < 0.0) {
                    out[n] = illinois(p, a, b, fa, fb, tol);
                    n += 1;
                }
                (a, fa) = (b, fb);
            }
            n
        }
    }
}

/// The root of `p` in `(a, b)`, where `p` is monotonic and `p(a)`, `p(b)` have opposite signs:
/// regula falsi with the Illinois modification (superlinear), to the relative resolution `tol`.
fn illinois(p: &[f64], mut a: f64, mut b: f64, mut fa: f64, mut fb: f64, tol: f64) -> f64 {
    let mut last_kept = 0i8;
    for _ in 0..200 {
        let mut c = if b > 16.0 * a.abs().max(1.0) {
            // A bracket over orders of magnitude (Cauchy's bound can be huge): halve it in
            // the logarithm first, where regula falsi would crawl.
            (a.abs().max(1.0) * b).sqrt()
        } else {
            (a * fb - b * fa) / (fb - fa)
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        if c <= a || c >= b {
            // No double lies strictly between a and b.
            return c;
        }
        let fc = horner(p, c);
        if fc == 0.0 {
            return c;
        }
        if (fc < 0.0) == (fb < 0.0) {
            (b, fb) = (c, fc);
            if last_kept == -1 {
                fa *= 0.5;
            }
            last_kept = -1;
        } else {
            (a, fa) = (c, fc);
            if last_kept == 1 {
                fb *= 0.5;
            }
            last_kept = 1;
        }
        if b - a <= tol * b.abs() {
            break;
        }
    }
    0.5 * (a + b)
}

/// OpenCV's tilted-sensor projection (the τx, τy coefficients) and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tilt {
    m: Matrix3<f64>,
    inv: Matrix3<f64>,
}

impl Tilt {
    fn new(tau_x: f64, tau_y: f64) -> Option<Self> {
        let (sx, cx) = tau_x.sin_cos();
        let (sy, cy) = tau_y.sin_cos();
        let rot_x = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
        let rot_y = Matrix3::new(cy, 0.0, -sy, 0.0, 1.0, 0.0, sy, 0.0, cy);
        let rxy = rot_y * rot_x;
        let proj_z = Matrix3::new(
            rxy[(2, 2)],
            0.0,
            -rxy[(0, 2)],
            0.0,
            rxy[(2, 2)],
            -rxy[(1, 2)],
            0.0,
            0.0,
            1.0,
        );
        let m = proj_z * rxy;
        Some(Tilt {
            m,
            inv: m.try_inverse()?,
        })
    }

    #[inline(always)]
    fn apply(&self, q: Vector2<f64>) -> Vector2<f64> {
        let w = self.m * Vector3::new(q.x, q.y, 1.0);
        let iz = 1.0 / w.z;
        Vector2::new(w.x * iz, w.y * iz)
    }

    #[inline(always)]
    fn apply_with_jacobian(&self, q: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let m = &self.m;
        let w = m * Vector3::new(q.x, q.y, 1.0);
        let iz = 1.0 / w.z;
        let (u, v) = (w.x * iz, w.y * iz);
        let j = Matrix2::new(
            (m[(0, 0)] - u * m[(2, 0)]) * iz,
            (m[(0, 1)] - u * m[(2, 1)]) * iz,
            (m[(1, 0)] - v * m[(2, 0)]) * iz,
            (m[(1, 1)] - v * m[(2, 1)]) * iz,
        );
        (Vector2::new(u, v), j)
    }

    /// The point whose tilt projection is `pd`, or `None` when it would be behind the sensor.
    #[inline(always)]
    fn undo(&self, pd: Vector2<f64>) -> Option<Vector2<f64>> {
        let v = self.inv * Vector3::new(pd.x, pd.y, 1.0);
        // apply() of the result divides by 1/v.z: the preimage is valid only for v.z > 0.
        (v.z > 0.0).then(|| Vector2::new(v.x / v.z, v.y / v.z))
    }
}

/// `cv2.fisheye`'s model: `θ = atan(r)`, `θ_d = θ·(1 + k1·θ² + k2·θ⁴ + k3·θ⁶ + k4·θ⁸)`,
/// distorted point `p·θ_d/r`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fisheye {
    k: [f64; 4],
    /// Largest incidence angle of the one-to-one range: the first zero of `dθ_d/dθ`, at most π/2.
    theta_max: f64,
    /// `θ_d(theta_max)`: distorted radii at or beyond it have no preimage.
    theta_d_max: f64,
    /// Series inverse `θ ≈ θ_d·(1 + i1·θ_d² + i2·θ_d⁴)`.
    i1: f64,
    i2: f64,
}

/// Below this undistorted radius the fisheye map is the identity to rounding (`θ_d/r = 1 +
/// O(r²)`), as in OpenCV.
const FISHEYE_TINY_RADIUS: f64 = 1e-8;
/// Newton steps of the fisheye's lockstep pass: from the series start (exact to O(θ_d⁷))
/// angles out to ~45° reach rounding in two or three (a lane that needs more goes one at a
/// time).
const FISHEYE_LANE_STEPS: usize = 3;
/// Below this radius the Jacobian's `(dθ_d/dr·r − θ_d)/r³` term is taken from its series.
const FISHEYE_SERIES_RADIUS: f64 = 1e-3;

impl Fisheye {
    fn new(k: [f64; 4]) -> Self {
        // dθ_d/dθ as a polynomial in u = θ², searched up to u = (π/2)².
        let slope = [1.0, 3.0 * k[0], 5.0 * k[1], 7.0 * k[2], 9.0 * k[3]];
        let mut roots = [0.0; MAX_DEGREE];
        let theta_max = if roots_between(&slope, 0.0, FRAC_PI_2 * FRAC_PI_2, &mut roots) > 0 {
            roots[0].sqrt()
        } else {
            FRAC_PI_2
        };
        let (i1, i2) = radial_series_inverse(k[0], 0.0, k[1], 0.0);
        let mut f = Fisheye {
            k,
            theta_max,
            theta_d_max: 0.0,
            i1,
            i2,
        };
        f.theta_d_max = f.theta_d(theta_max);
        f
    }

    #[inline(always)]
    fn theta_d(&self, theta: f64) -> f64 {
        let k = &self.k;
        let u = theta * theta;
        theta * (1.0 + u * (k[0] + u * (k[1] + u * (k[2] + u * k[3]))))
    }

    /// `dθ_d/dθ`.
    #[inline(always)]
    fn slope(&self, theta: f64) -> f64 {
        let k = &self.k;
        let u = theta * theta;
        1.0 + u * (3.0 * k[0] + u * (5.0 * k[1] + u * (7.0 * k[2] + u * 9.0 * k[3])))
    }

    #[inline(always)]
    fn map(&self, p: Vector2<f64>) -> Vector2<f64> {
        let r = p.norm();
        if r < FISHEYE_TINY_RADIUS {
            return p;
        }
        p * (self.theta_d(r.atan()) / r)
    }

    #[inline(always)]
    fn map_with_jacobian(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let r2 = p.norm_squared();
        let r = r2.sqrt();
        if r < FISHEYE_TINY_RADIUS {
            return (p, Matrix2::identity());
        }
        let theta = r.atan();
        let td = self.theta_d(theta);
        // p_d = f(r)·p with f = θ_d/r, so J = f·I + (f'(r)/r)·p·pᵀ.
        let f = td / r;
        let g = if r < FISHEYE_SERIES_RADIUS {
            // θ_d = r + a·r³ + b·r⁵ + O(r⁷) ⇒ f'/r = 2a + 4b·r².
            let k = &self.k;
            let a = k[0] - 1.0 / 3.0;
            let b = 0.2 - k[0] + k[1];
            2.0 * a + 4.0 * b * r2
        } else {
            (self.slope(theta) * r / (1.0 + r2) - td) / (r2 * r)
        };
        let j = Matrix2::new(
            f + g * p.x * p.x,
            g * p.x * p.y,
            g * p.x * p.y,
            f + g * p.y * p.y,
        );
        (p * f, j)
    }

    /// The series inverse of `θ_d` at `target`, Newton's start: `θ_d·(1 + i1·θ_d² + i2·θ_d⁴)`,
    /// exact to O(θ_d⁷).
    #[inline(always)]
    fn series_start(&self, target: f64) -> f64 {
        let s = target * target;
        target * (1.0 + s * (self.i1 + s * self.i2))
    }

    /// [`Fisheye::invert`] for `N` points at once, without branches: its iteration step for
    /// step — the series start, Newton steps on `θ_d(θ) = |pd|` inside the shrinking bracket,
    /// each lane frozen at the first iterate within the tolerance — for [`FISHEYE_LANE_STEPS`]
    /// steps, then `r = tan θ` (the tangents one lane at a time in a loop of their own). A lane
    /// is settled only where [`Fisheye::invert`] would have taken the same iterates and stopped
    /// at the same one (no bisection, no rounding-level exit, converged within the steps), so a
    /// settled lane's result is its result bit for bit; unsettled lanes are for the caller to
    /// redo with it.
    #[inline(always)]
    fn invert_lanes<const N: usize>(
        &self,
        pd: &[Vector2<f64>; N],
    ) -> ([Vector2<f64>; N], [bool; N]) {
        // Failed tests counted as a number, not a flag (see `invert_lanes`); NaN fails them.
        let miss = |ok: bool| if ok { 0.0 } else { 1.0 };
        let (mut target, mut theta, mut misses) = ([0.0; N], [0.0; N], [0.0f64; N]);
        let (mut lo, mut hi, mut done) = ([0.0; N], [self.theta_max; N], [0.0f64; N]);
        for l in 0..N {
            target[l] = pd[l].norm();
            theta[l] = self.series_start(target[l]);
            misses[l] = miss(target[l] >= FISHEYE_TINY_RADIUS)
                + miss(target[l] < self.theta_d_max)
                + miss((theta[l] > 0.0) & (theta[l] < self.theta_max));
        }
        for _ in 0..FISHEYE_LANE_STEPS {
            for l in 0..N {
                let e = self.theta_d(theta[l]) - target[l];
                let tol = 4.0 * f64::EPSILON * (1.0 + target[l]);
                // `done` as a number too: positive once a lane has converged.
                done[l] += 1.0 - miss(e.abs() <= tol);
                let live = done[l] == 0.0;
                let above = e > 0.0;
                let l_lo = if above { lo[l] } else { theta[l] };
                let l_hi = if above { theta[l] } else { hi[l] };
                let next = theta[l] - e / self.slope(theta[l]);
                let rounding_step = (next - theta[l]).abs() <= 2.0 * f64::EPSILON * theta[l];
                let bad = miss((next > l_lo) & (next < l_hi)) + 1.0 - miss(rounding_step);
                misses[l] += if live { bad } else { 0.0 };
                lo[l] = if live { l_lo } else { lo[l] };
                hi[l] = if live { l_hi } else { hi[l] };
                theta[l] = if live { next } else { theta[l] };
            }
        }
        for l in 0..N {
            let e = self.theta_d(theta[l]) - target[l];
            let tol = 4.0 * f64::EPSILON * (1.0 + target[l]);
            misses[l] += miss((done[l] > 0.0) | (e.abs() <= tol));
        }
        let mut tan = [0.0; N];
        for l in 0..N {
            tan[l] = theta[l].tan();
        }
        let mut out = [Vector2::zeros(); N];
        for l in 0..N {
            out[l] = pd[l] * (tan[l] / target[l]);
        }
        (out, std::array::from_fn(|l| misses[l] == 0.0))
    }

    /// The undistorted point of `pd`: Newton's method on `θ_d(θ) = |pd|` over the monotonic
    /// range `[0, θ_max)`, safeguarded by bisection, then `r = tan θ`.
    #[inline(always)]
    fn invert(&self, pd: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        let fail = Err(Error::UndistortionFailed { index });
        let target = pd.norm();
        if target < FISHEYE_TINY_RADIUS {
            // The forward map is the identity there.
            return if target.is_finite() { Ok(pd) } else { fail };
        }
        if !(target < self.theta_d_max) {
            return fail;
        }
        let tol = 4.0 * f64::EPSILON * (1.0 + target);
        let (mut lo, mut hi) = (0.0, self.theta_max);
        // The series inverse as the start, kept inside the bracket.
        let mut theta = self.series_start(target);
        if !(theta > lo && theta < hi) {
            theta = 0.5 * (lo + hi);
        }
        let mut converged = false;
        for _ in 0..MAX_NEWTON_STEPS {
            let e = self.theta_d(theta) - target;
            if e.abs() <= tol {
                converged = true;
                break;
            }
            if e > 0.0 {
                hi = theta;
            } else {
                lo = theta;
            }
            let mut next = theta - e / self.slope(theta);
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - theta).abs() <= 2.0 * f64::EPSILON * theta {
                // Rounding-level step: accept if the residual is still tiny.
                converged = e.abs() <= 16.0 * tol;
                break;
            }
            theta = next;
        }
        if !converged {
            return fail;
        }
        Ok(pd * (theta.tan() / target))
    }
}

/// The fisheye camera's projection of many points at once ([`Camera::fisheye_lanes`]).
#[derive(Clone, Copy)]
pub(crate) struct FisheyeLanes<'a> {
    camera: &'a Camera,
    model: &'a Fisheye,
}

impl FisheyeLanes<'_> {
    /// [`Camera::project`] of `N` camera-frame points, bit for bit: the arctangents one lane at
    /// a time in a loop of their own (a library call amid the lane arithmetic would spill every
    /// lane around it), the rest lane by lane and without a branch (the identity below
    /// [`FISHEYE_TINY_RADIUS`] as a factor of exactly 1).
    #[inline(always)]
    pub(crate) fn project<const N: usize>(&self, x: &[Vector3<f64>; N]) -> [Vector2<f64>; N] {
        let mut p = [Vector2::zeros(); N];
        let mut r = [0.0; N];
        for l in 0..N {
            let iz = 1.0 / x[l].z;
            p[l] = Vector2::new(x[l].x * iz, x[l].y * iz);
            r[l] = p[l].norm();
        }
        let mut theta = [0.0; N];
        for l in 0..N {
            theta[l] = r[l].atan();
        }
        let mut out = [Vector2::zeros(); N];
        for l in 0..N {
            let ratio = if r[l] < FISHEYE_TINY_RADIUS {
                1.0
            } else {
                self.model.theta_d(theta[l]) / r[l]
            };
            out[l] = self.camera.apply_intrinsics(p[l] * ratio);
        }
        out
    }
}

/// A computation over the points of a camera that wants its projection specialised to the lens
/// model (see [`Camera::with_projection`]).
pub trait WithProjection {
    /// What the computation returns.
    type Output;
    /// Runs with `project`, the camera's [`Camera::project`] for its lens model.
    fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> Self::Output;
}

/// A calibrated camera: intrinsic matrix `K` (with optional skew) and a lens model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, in pixels: `pixel = K·[x_d, y_d, 1]` for the
    /// distorted normalised point `(x_d, y_d)`. For the fisheye model `s = alpha·fx` with
    /// `cv2.fisheye`'s skew `alpha` (the K that `cv2.fisheye.calibrate` returns holds exactly
    /// that; `cv2.fisheye.projectPoints` ignores `K[0,1]` and takes `alpha` separately).
    pub k: Matrix3<f64>,
    /// The lens model between undistorted and distorted normalised coordinates.
    pub distortion: Distortion,
    k_inv: Matrix3<f64>,
}

impl Camera {
    /// From a 3×3 row-major camera matrix and OpenCV distortion coefficients (may be empty).
    pub fn new(k: Matrix3<f64>, dist: &[f64]) -> Result<Self> {
        let k_inv = intrinsics_inverse(&k)?;
        Ok(Camera {
            k,
            distortion: Distortion::from_slice(dist)?,
            k_inv,
        })
    }

    /// A fisheye camera as `cv2.fisheye` models it: `K` (skew `K[0,1] = alpha·fx`) and
    /// coefficients `[k1, k2, k3, k4]`.
    pub fn fisheye(k: Matrix3<f64>, coefficients: [f64; 4]) -> Result<Self> {
        Self::with_distortion(k, Distortion::fisheye(coefficients)?)
    }

    /// From a camera matrix and any lens model.
    pub fn with_distortion(k: Matrix3<f64>, distortion: Distortion) -> Result<Self> {
        Ok(Camera {
            k,
            distortion,
            k_inv: intrinsics_inverse(&k)?,
        })
    }

    /// `K⁻¹`, as [`Camera::normalize`] applies it (for the batch kernel's lanes).
    #[inline(always)]
    pub(crate) fn k_inv(&self) -> &Matrix3<f64> {
        &self.k_inv
    }

    /// Pixel → distorted normalised coordinates (`K⁻¹`).
    #[inline(always)]
    fn unproject_intrinsics(&self, px: [f64; 2]) -> Vector2<f64> {
        let ki = &self.k_inv;
        Vector2::new(
            ki[(0, 0)] * px[0] + ki[(0, 1)] * px[1] + ki[(0, 2)],
            ki[(1, 1)] * px[1] + ki[(1, 2)],
        )
    }

    /// Distorted normalised coordinates → pixel (`K`).
    #[inline(always)]
    fn apply_intrinsics(&self, pd: Vector2<f64>) -> Vector2<f64> {
        let k = &self.k;
        Vector2::new(
            k[(0, 0)] * pd.x + k[(0, 1)] * pd.y + k[(0, 2)],
            k[(1, 1)] * pd.y + k[(1, 2)],
        )
    }

    /// Pixel → undistorted normalised coordinates; [`Error::UndistortionFailed`] (naming
    /// `index`) where the lens model cannot be inverted.
    #[inline]
    pub fn normalize(&self, px: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        self.distortion
            .undistort(self.unproject_intrinsics([px.x, px.y]), index)
    }

    /// Undistorted normalised coordinates → pixels.
    #[inline(always)]
    pub fn denormalize(&self, p: Vector2<f64>) -> Vector2<f64> {
        self.apply_intrinsics(self.distortion.distort(p))
    }

    /// [`Camera::denormalize`] and its Jacobian `∂pixel/∂p` (2×2, pixels per normalised unit).
    #[inline]
    pub fn denormalize_with_jacobian(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let (pd, jd) = self.distortion.distort_with_jacobian(p);
        let k = &self.k;
        let k2 = Matrix2::new(k[(0, 0)], k[(0, 1)], 0.0, k[(1, 1)]);
        (self.apply_intrinsics(pd), k2 * jd)
    }

    /// Projects a point in camera coordinates to pixels (z must be non-zero; a point behind the
    /// camera projects through `(x/z, y/z)` like OpenCV's, so test `z > 0` first).
    #[inline(always)]
    pub fn project(&self, x: &Vector3<f64>) -> Vector2<f64> {
        let iz = 1.0 / x.z;
        self.denormalize(Vector2::new(x.x * iz, x.y * iz))
    }

    /// Runs `w` with this camera's projection monomorphised for its lens model: the model is
    /// dispatched once here rather than once per point, and the projection inlines into the
    /// caller's loop with its constants hoisted (what scoring many points needs).
    #[inline(always)]
    pub fn with_projection<W: WithProjection>(&self, w: W) -> W::Output {
        #[inline(always)]
        fn dehomogenise(x: &Vector3<f64>) -> Vector2<f64> {
            let iz = 1.0 / x.z;
            Vector2::new(x.x * iz, x.y * iz)
        }
        match &self.distortion.kernel {
            Kernel::None => w.run(|x| self.apply_intrinsics(dehomogenise(x))),
            Kernel::Polynomial(m) => w.run(|x| self.apply_intrinsics(m.map(dehomogenise(x)))),
            Kernel::Full(m, None) => w.run(|x| self.apply_intrinsics(m.map(dehomogenise(x)))),
            Kernel::Full(m, Some(t)) => {
                w.run(|x| self.apply_intrinsics(t.apply(m.map(dehomogenise(x)))))
            }
            Kernel::Fisheye(f) => w.run(|x| self.apply_intrinsics(f.map(dehomogenise(x)))),
        }
    }

    /// The fisheye model's projection of many points at once, `None` for the other models.
    #[inline(always)]
    pub(crate) fn fisheye_lanes(&self) -> Option<FisheyeLanes<'_>> {
        match &self.distortion.kernel {
            Kernel::Fisheye(model) => Some(FisheyeLanes {
                camera: self,
                model,
            }),
            _ => None,
        }
    }

    /// [`Camera::project`] and its Jacobian `∂pixel/∂X` (2×3) with respect to the camera-frame
    /// point.
    #[inline]
    pub fn project_with_jacobian(&self, x: &Vector3<f64>) -> (Vector2<f64>, Matrix2x3<f64>) {
        let iz = 1.0 / x.z;
        let p = Vector2::new(x.x * iz, x.y * iz);
        let (px, j) = self.denormalize_with_jacobian(p);
        let jpi = Matrix2x3::new(iz, 0.0, -p.x * iz, 0.0, iz, -p.y * iz);
        (px, j * jpi)
    }

    /// Normalises every pixel of `pixels` into `out` (cleared first; no allocation beyond its
    /// one reservation). The lens model is dispatched once, outside the loop.
    pub fn normalize_all(&self, pixels: &[[f64; 2]], out: &mut Vec<Vector2<f64>>) -> Result<()> {
        out.clear();
        out.reserve(pixels.len());
        self.normalize_to(pixels, &mut |q| out.extend_from_slice(q))
    }

    /// [`Camera::normalize_all`] for a fixed number of points, on the stack (a marker's
    /// corners: `solve_square` needs no heap).
    pub fn normalize_array<const N: usize>(
        &self,
        pixels: &[[f64; 2]; N],
    ) -> Result<[Vector2<f64>; N]> {
        let mut out = [Vector2::zeros(); N];
        let mut written = 0;
        self.normalize_to(pixels, &mut |q| {
            out[written..written + q.len()].copy_from_slice(q);
            written += q.len();
        })?;
        Ok(out)
    }

    /// Normalises `pixels` in order, handing the results to `emit` (a lockstep chunk's at once,
    /// so that a caller's copy is one slice copy rather than one push per point); the AVX2 build where the CPU
    /// has it and the lens model is OpenCV's.
    #[inline(always)]
    fn normalize_to(
        &self,
        pixels: &[[f64; 2]],
        emit: &mut impl FnMut(&[Vector2<f64>]),
    ) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if !matches!(self.distortion.kernel, Kernel::None) && std::is_x86_feature_detected!("avx2")
        {
            // SAFETY: the CPU has AVX2 (detected just above, cached by std).
            return unsafe { self.normalize_avx2(pixels, emit) };
        }
        self.normalize_with(pixels, emit)
    }

    /// [`Camera::normalize_to`] compiled for AVX2: the lockstep lanes of [`invert_lanes`] fill
    /// 4-wide registers and three-operand instructions drop SSE2's register copies, about half
    /// the instructions. Without FMA contraction (Rust never fuses `a·b + c` on its own) the
    /// arithmetic, and so every result, is bit for bit that of the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn normalize_avx2(
        &self,
        pixels: &[[f64; 2]],
        emit: &mut impl FnMut(&[Vector2<f64>]),
    ) -> Result<()> {
        self.normalize_with(pixels, emit)
    }

    /// The body of [`Camera::normalize_to`]: the lens model dispatched once, outside the loop.
    #[inline(always)]
    fn normalize_with(
        &self,
        pixels: &[[f64; 2]],
        emit: &mut impl FnMut(&[Vector2<f64>]),
    ) -> Result<()> {
        match &self.distortion.kernel {
            Kernel::None => self.normalize_each(pixels, 0, emit, |d, _| Ok(d)),
            Kernel::Polynomial(m) => self.normalize_lanes(pixels, emit, m, Some),
            Kernel::Full(m, None) => self.normalize_lanes(pixels, emit, m, Some),
            Kernel::Full(m, Some(t)) => self.normalize_lanes(pixels, emit, m, |d| t.undo(d)),
            Kernel::Fisheye(f) => self.normalize_lanes(pixels, emit, f, Some),
        }
    }

    /// Normalises `pixels` (the first being point `first`) one at a time.
    #[inline(always)]
    fn normalize_each(
        &self,
        pixels: &[[f64; 2]],
        first: usize,
        emit: &mut impl FnMut(&[Vector2<f64>]),
        undistort: impl Fn(Vector2<f64>, usize) -> Result<Vector2<f64>>,
    ) -> Result<()> {
        for (i, p) in pixels.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(Error::NonFinite {
                    what: "image_points",
                    index: first + i,
                });
            }
            emit(&[undistort(self.unproject_intrinsics(*p), first + i)?]);
        }
        Ok(())
    }

    /// Normalises `pixels` through an OpenCV map `m`, [`LANES`] points at a time in lockstep
    /// ([`invert_lanes`]); `untilt` takes a distorted normalised point to the target of `m`
    /// (`None`: no preimage). A remainder of [`LANES_WORTH_PADDING`] points or more is padded
    /// to a pass, [`SMALL_LANES`] wide when it fits (cheaper than one point at a time). A lane
    /// the lockstep pass does not settle, and any chunk with a non-finite pixel, goes through
    /// the one-point path, so results and errors (the first failing index) are those of that
    /// path.
    #[inline(always)]
    fn normalize_lanes<M: Inverse>(
        &self,
        pixels: &[[f64; 2]],
        emit: &mut impl FnMut(&[Vector2<f64>]),
        m: &M,
        untilt: impl Fn(Vector2<f64>) -> Option<Vector2<f64>>,
    ) -> Result<()> {
        let (chunks, rest) = pixels.as_chunks::<LANES>();
        for (c, chunk) in chunks.iter().enumerate() {
            self.lockstep_chunk(chunk, LANES, c * LANES, emit, m, &untilt)?;
        }
        let first = chunks.len() * LANES;
        if rest.len() < LANES_WORTH_PADDING {
            self.normalize_each(rest, first, emit, |d, i| invert_untilted(m, &untilt, d, i))
        } else if rest.len() <= SMALL_LANES {
            self.padded_chunk::<M, SMALL_LANES>(rest, first, emit, m, &untilt)
        } else {
            self.padded_chunk::<M, LANES>(rest, first, emit, m, &untilt)
        }
    }

    /// [`Camera::lockstep_chunk`] of the `rest.len() ≤ N` points of `rest`, padded to `N` with
    /// its last point.
    #[inline(always)]
    fn padded_chunk<M: Inverse, const N: usize>(
        &self,
        rest: &[[f64; 2]],
        first: usize,
        emit: &mut impl FnMut(&[Vector2<f64>]),
        m: &M,
        untilt: &impl Fn(Vector2<f64>) -> Option<Vector2<f64>>,
    ) -> Result<()> {
        let mut padded = [rest[rest.len() - 1]; N];
        padded[..rest.len()].copy_from_slice(rest);
        self.lockstep_chunk(&padded, rest.len(), first, emit, m, untilt)
    }

    /// One chunk of [`Camera::normalize_lanes`]: its first `count` points are real (the rest
    /// padding), the first being point `first`. A method, not a closure: a closure called
    /// twice is compiled out of line, and out of line it would lose the caller's AVX2.
    #[inline(always)]
    fn lockstep_chunk<M: Inverse, const N: usize>(
        &self,
        chunk: &[[f64; 2]; N],
        count: usize,
        first: usize,
        emit: &mut impl FnMut(&[Vector2<f64>]),
        m: &M,
        untilt: &impl Fn(Vector2<f64>) -> Option<Vector2<f64>>,
    ) -> Result<()> {
        let one = |d: Vector2<f64>, i: usize| invert_untilted(m, untilt, d, i);
        // Finiteness as a number: x·0 is NaN exactly for a non-finite x (one test, no branch
        // per coordinate).
        let mut probe = 0.0;
        for p in chunk {
            probe += p[0] * 0.0 + p[1] * 0.0;
        }
        if probe != 0.0 {
            return self.normalize_each(&chunk[..count], first, emit, one);
        }
        let mut d = [Vector2::zeros(); N];
        for (d, p) in d.iter_mut().zip(chunk) {
            *d = self.unproject_intrinsics(*p);
        }
        let t = d.map(untilt);
        let (p, settled) = m.lanes(&t.map(|x| x.unwrap_or(d[0])));
        let mut out = p;
        for l in 0..count {
            if !(settled[l] && t[l].is_some()) {
                out[l] = one(d[l], first + l)?;
            }
        }
        emit(&out[..count]);
        Ok(())
    }
}

/// [`Inverse::one`] after `untilt` (the tilt's inverse, or nothing), for the one-point path.
#[inline(always)]
fn invert_untilted<M: Inverse>(
    m: &M,
    untilt: &impl Fn(Vector2<f64>) -> Option<Vector2<f64>>,
    d: Vector2<f64>,
    index: usize,
) -> Result<Vector2<f64>> {
    match untilt(d) {
        Some(t) => m.one(t, index),
        None => Err(Error::UndistortionFailed { index }),
    }
}

/// A lens map's inverse as [`Camera::normalize_lanes`] runs it: many points in lockstep
/// without branches (the lanes it does not settle redone one at a time), or one point.
trait Inverse {
    /// The preimages of `t` and which lanes are settled (accepted as [`Inverse::one`] would).
    fn lanes<const N: usize>(&self, t: &[Vector2<f64>; N]) -> ([Vector2<f64>; N], [bool; N]);
    /// The preimage of `t` (point `index`), or the error naming it.
    fn one(&self, t: Vector2<f64>, index: usize) -> Result<Vector2<f64>>;
}

impl<M: PlaneMap> Inverse for M {
    #[inline(always)]
    fn lanes<const N: usize>(&self, t: &[Vector2<f64>; N]) -> ([Vector2<f64>; N], [bool; N]) {
        invert_lanes(self, t)
    }

    #[inline(always)]
    fn one(&self, t: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        invert(self, t, index)
    }
}

impl Inverse for Fisheye {
    #[inline(always)]
    fn lanes<const N: usize>(&self, t: &[Vector2<f64>; N]) -> ([Vector2<f64>; N], [bool; N]) {
        self.invert_lanes(t)
    }

    #[inline(always)]
    fn one(&self, t: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        self.invert(t, index)
    }
}

/// Validates an intrinsic matrix and returns its inverse.
fn intrinsics_inverse(k: &Matrix3<f64>) -> Result<Matrix3<f64>> {
    if let Some(index) = k.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite {
            what: "camera_matrix",
            // nalgebra iterates column-major: report the row, as in the row-major input.
            index: index % 3,
        });
    }
    if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 {
        return Err(Error::InvalidCameraMatrix(
            "its bottom-left entries must be zero (upper triangular)",
        ));
    }
    if k[(2, 2)] != 1.0 {
        return Err(Error::InvalidCameraMatrix("K[2,2] must be 1"));
    }
    let (fx, fy) = (k[(0, 0)], k[(1, 1)]);
    if fx == 0.0 || fy == 0.0 {
        return Err(Error::InvalidCameraMatrix(
            "fx and fy must be non-zero (singular matrix)",
        ));
    }
    // Relative conditioning: a focal length 1e-12 of the other is singular in practice.
    let ratio = (fx / fy).abs();
    if !(1e-9..=1e9).contains(&ratio) || (k[(0, 1)] / fy).abs() > 1e9 {
        return Err(Error::InvalidCameraMatrix("it is numerically singular"));
    }
    let s = k[(0, 1)];
    let (cx, cy) = (k[(0, 2)], k[(1, 2)]);
    Ok(Matrix3::new(
        1.0 / fx,
        -s / (fx * fy),
        (s * cy - cx * fy) / (fx * fy),
        0.0,
        1.0 / fy,
        -cy / fy,
        0.0,
        0.0,
        1.0,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// All 14 coefficients of a strong lens (tests/camera.rs's `lenses()` uses the same).
    const STRONG_FULL_MODEL: [f64; 14] = [
        0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04, 1e-3, -2e-4, 8e-4, 1e-4, 0.01, -0.008,
    ];

    #[test]
    fn undistort_inverts_distort_for_every_coefficient_count() {
        let full = [
            -0.28, 0.07, 1e-3, -5e-4, 0.01, 0.002, -0.001, 0.0005, 1e-3, -1e-4, 2e-3, 1e-4, 0.01,
            -0.02,
        ];
        for len in [4usize, 5, 8, 12, 14] {
            let d = Distortion::from_slice(&full[..len]).unwrap();
            for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4), (0.1, 0.55)] {
                let p = Vector2::new(x, y);
                let back = d.undistort(d.distort(p), 0).unwrap();
                assert!((back - p).norm() < 1e-13, "len {len} p {p:?} back {back:?}");
            }
        }
    }

    #[test]
    fn the_avx2_build_gives_the_portable_results_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let k = Matrix3::new(800.0, 1.5, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
            let full = STRONG_FULL_MODEL;
            let mut rng = crate::rng::SplitMix64::from_name("avx2_bit_for_bit");
            let px: Vec<[f64; 2]> = (0..203)
                .map(|_| [rng.range(0.0, 640.0), rng.range(0.0, 480.0)])
                .collect();
            let fisheye = Camera::fisheye(k, [0.05, -0.01, 0.003, -0.0005]).unwrap();
            for d in [
                &[-0.21, 0.05, 8e-4, -6e-4, 0.012][..],
                &full[..8],
                &full,
                &[],
            ] {
                let cam = if d.is_empty() {
                    fisheye
                } else {
                    Camera::new(k, d).unwrap()
                };
                let (mut portable, mut avx2) = (Vec::new(), Vec::new());
                cam.normalize_with(&px, &mut |q| portable.extend_from_slice(q))
                    .unwrap();
                // SAFETY: AVX2 was detected above.
                unsafe { cam.normalize_avx2(&px, &mut |q| avx2.extend_from_slice(q)) }.unwrap();
                assert_eq!(portable, avx2, "{d:?}");
            }
        }
    }

    #[test]
    fn coefficient_groups_pick_their_kernel() {
        let kind = |d: &[f64]| match Distortion::from_slice(d).unwrap().kernel {
            Kernel::None => "none",
            Kernel::Polynomial(_) => "polynomial",
            Kernel::Full(_, None) => "full",
            Kernel::Full(_, Some(_)) => "tilted",
            Kernel::Fisheye(_) => "fisheye",
        };
        assert_eq!(kind(&[]), "none");
        assert_eq!(kind(&[0.0; 5]), "none");
        assert_eq!(kind(&[0.1, 0.0, 0.0, 0.0]), "polynomial");
        assert_eq!(kind(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0]), "full");
        let mut prism = [0.0; 12];
        prism[11] = 1e-3;
        assert_eq!(kind(&prism), "full");
        let mut tilt = [0.0; 14];
        tilt[13] = 1e-3;
        assert_eq!(kind(&tilt), "tilted");
    }

    #[test]
    fn fold_limit_of_a_cubic_is_its_first_positive_root() {
        // r·(1 + k1·r²) with k1 < 0 peaks where 1 + 3·k1·r² = 0.
        let k1 = -0.25;
        let s = opencv_fold_limit(&[k1, 0.0, 0.0], &[0.0, 0.0, 0.0]);
        assert!((s - 1.0 / (3.0 * 0.25)).abs() < 1e-14 * s, "{s}");
        // Pincushion: no fold.
        assert_eq!(
            opencv_fold_limit(&[0.2, 0.01, 0.0], &[0.0, 0.0, 0.0]),
            f64::INFINITY
        );
        // A pole of the rational model (b(s) = 1 − s) limits the range even without a fold.
        let s = opencv_fold_limit(&[0.0, 0.0, 0.0], &[-1.0, 0.0, 0.0]);
        assert!((s - 1.0).abs() < 1e-14, "{s}");
    }

    #[test]
    fn roots_between_finds_every_real_root_in_the_interval() {
        let from_roots = |r: &[f64]| {
            let mut p = vec![1.0];
            for &x in r {
                let mut q = vec![0.0; p.len() + 1];
                poly_mul(&p, &[-x, 1.0], &mut q);
                p = q;
            }
            p
        };
        let mut out = [0.0; MAX_DEGREE];
        let six = [0.5, 1.0, 2.0, 3.0, 4.0, 5.5];
        let n = roots_between(&from_roots(&six), 0.0, 10.0, &mut out);
        assert_eq!(n, 6);
        for (r, e) in out.iter().zip(six) {
            assert!((r - e).abs() < 1e-12, "{out:?}");
        }
        // Only those inside the open interval.
        assert_eq!(roots_between(&from_roots(&six), 1.5, 4.5, &mut out), 3);
        assert!((out[0] - 2.0).abs() < 1e-12 && (out[2] - 4.0).abs() < 1e-12);
        // A double root (a touch of zero at a critical point) counts once.
        assert_eq!(
            roots_between(&from_roots(&[1.0, 1.0, 2.0]), 0.0, 3.0, &mut out),
            2
        );
        assert_eq!(out[..2], [1.0, 2.0]);
        // None: 1 + s² + s⁴; and a leading zero coefficient lowers the degree.
        assert_eq!(
            roots_between(&[1.0, 0.0, 1.0, 0.0, 1.0], 0.0, 10.0, &mut out),
            0
        );
        assert_eq!(
            roots_between(&[-1.0, 2.0, 0.0, 0.0], 0.0, 10.0, &mut out),
            1
        );
        assert_eq!(out[0], 0.5);
    }

    /// The lockstep pass is the fast path of every batch: on ordinary lenses, within 0.4 of the
    /// axis (undistorted; a 640 × 480 image at f = 800 px reaches 0.5), it settles every point
    /// in its two steps from the series start, to what [`invert`] returns. (Farther out these
    /// strong test lenses need more steps: from 0.44 on, up to a third of the points go on to
    /// the one-point path.) A worse start, step or acceptance test would not
    /// change a result (unsettled lanes are redone by `invert`) but would make every batch pay
    /// the one-point path: this pins the fast path's contract, not a timing.
    #[test]
    fn the_lockstep_pass_settles_every_point_of_an_ordinary_lens() {
        type Lockstep<'a> =
            dyn Fn(&[Vector2<f64>; LANES]) -> ([Vector2<f64>; LANES], [bool; LANES]) + 'a;
        let full = STRONG_FULL_MODEL;
        let mut rng = crate::rng::SplitMix64::from_name("lockstep_settles_ordinary_lenses");
        for coefficients in [
            &[-0.21, 0.05, 8e-4, -6e-4, 0.012][..],
            &full[..8],
            &full[..12],
        ] {
            let d = Distortion::from_slice(coefficients).unwrap();
            for _ in 0..250 {
                let targets: [Vector2<f64>; LANES] = std::array::from_fn(|_| {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    let r = 0.4 * rng.uniform().sqrt();
                    d.distort(Vector2::new(a.cos(), a.sin()) * r)
                });
                let check = |m: &Lockstep, one: &dyn Fn(Vector2<f64>) -> Result<Vector2<f64>>| {
                    let (p, settled) = m(&targets);
                    for l in 0..LANES {
                        assert!(
                            settled[l],
                            "{coefficients:?}: lane {l} ({:?}) unsettled",
                            targets[l]
                        );
                        let q = one(targets[l]).unwrap();
                        assert!(
                            (p[l] - q).norm() <= 4.0 * f64::EPSILON * (1.0 + q.norm()),
                            "{coefficients:?}: lane {l}: {:?} against {q:?}",
                            p[l]
                        );
                    }
                };
                match &d.kernel {
                    Kernel::Polynomial(m) => check(&|t| invert_lanes(m, t), &|t| invert(m, t, 0)),
                    Kernel::Full(m, None) => check(&|t| invert_lanes(m, t), &|t| invert(m, t, 0)),
                    _ => unreachable!("{coefficients:?}"),
                }
            }
        }
    }

    #[test]
    fn the_fisheye_lockstep_pass_settles_ordinary_points_and_only_what_invert_accepts() {
        let f = match Distortion::fisheye([0.05, -0.01, 0.003, -0.0005])
            .unwrap()
            .kernel
        {
            Kernel::Fisheye(f) => f,
            _ => unreachable!(),
        };
        // A lens that folds: θ_d stops increasing before 90°.
        let folding = match Distortion::fisheye([-0.3, 0.0, 0.0, 0.0]).unwrap().kernel {
            Kernel::Fisheye(f) => f,
            _ => unreachable!(),
        };
        assert!(folding.theta_max < 1.2);
        let mut rng = crate::rng::SplitMix64::from_name("fisheye_lockstep");
        let (mut ordinary, mut settled_ordinary) = (0, 0);
        for step in 0..100 {
            // Undistorted radii out to 1.5 (56°), a few at the axis and beyond the fold.
            let mut pd: [Vector2<f64>; LANES] = std::array::from_fn(|_| {
                let a = rng.range(0.0, std::f64::consts::TAU);
                f.map(Vector2::new(a.cos(), a.sin()) * rng.range(0.0, 1.5))
            });
            if step % 10 == 0 {
                pd[1] = Vector2::new(3e-9, 0.0);
                pd[2] = Vector2::new(f64::NAN, 0.1);
            }
            for (m, pd) in [(&f, pd), (&folding, pd.map(|p| p * 1.3))] {
                let (lanes, settled) = m.invert_lanes(&pd);
                for l in 0..LANES {
                    let one = m.invert(pd[l], l);
                    let inside_45 = one.as_ref().is_ok_and(|p| p.norm() < 1.0);
                    if std::ptr::eq(m, &f) && inside_45 && pd[l].norm() > 1e-6 {
                        ordinary += 1;
                    }
                    if !settled[l] {
                        continue;
                    }
                    // What invert accepts, to rounding: its preimage and the forward model.
                    let one = one.expect("a settled lane has a preimage");
                    assert_eq!(
                        (lanes[l].x.to_bits(), lanes[l].y.to_bits()),
                        (one.x.to_bits(), one.y.to_bits()),
                        "a settled lane is invert's result"
                    );
                    let back = m.map(lanes[l]);
                    assert!((back - pd[l]).norm() <= 16.0 * f64::EPSILON * (1.0 + pd[l].norm()));
                    if std::ptr::eq(m, &f) && lanes[l].norm() < 1.0 {
                        settled_ordinary += 1;
                    }
                }
                if step % 10 == 0 {
                    assert!(
                        !settled[1] && !settled[2],
                        "the axis and NaN go one at a time"
                    );
                }
            }
        }
        // Every lane out to 45° settles (off the axis).
        assert!(ordinary > 400, "{ordinary}");
        assert_eq!(settled_ordinary, ordinary);
    }

    #[test]
    fn the_fisheye_lanes_project_as_the_camera_does_bit_for_bit() {
        let k = Matrix3::new(800.0, 1.5, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
        let cam = Camera::fisheye(k, [0.05, -0.01, 0.003, -0.0005]).unwrap();
        let lanes = cam.fisheye_lanes().unwrap();
        assert!(Camera::new(k, &[-0.21, 0.05, 0.0, 0.0])
            .unwrap()
            .fisheye_lanes()
            .is_none());
        let mut rng = crate::rng::SplitMix64::from_name("fisheye_lanes_bit_for_bit");
        for step in 0..50 {
            let mut x: [Vector3<f64>; 8] = std::array::from_fn(|_| {
                Vector3::new(
                    rng.range(-1.5, 1.5),
                    rng.range(-1.5, 1.5),
                    rng.range(-0.2, 1.0),
                )
            });
            // On the axis and within the identity radius, behind the camera, NaN.
            x[0] = Vector3::new(0.0, 0.0, 1.0);
            x[1] = Vector3::new(3e-9, -2e-9, 0.7);
            x[2].z = -x[2].z.abs() - 0.1;
            if step == 0 {
                x[3] = Vector3::new(f64::NAN, 0.1, 1.0);
            }
            let got = lanes.project(&x);
            for (p, g) in x.iter().zip(&got) {
                let want = cam.project(p);
                assert_eq!(
                    (want.x.to_bits(), want.y.to_bits()),
                    (g.x.to_bits(), g.y.to_bits()),
                    "{p:?}"
                );
            }
        }
    }

    /// A lane's result does not depend on the width of its pass: the four-lane pass a marker's
    /// corners take gives the bits of the eight-lane pass of a batch (which the square batch's
    /// bit-for-bit equality with the single call rests on), settled or not.
    #[test]
    fn a_lane_gives_the_same_bits_in_a_pass_of_four_and_of_eight() {
        type Narrow<'a> = dyn Fn(&[Vector2<f64>; SMALL_LANES]) -> ([Vector2<f64>; SMALL_LANES], [bool; SMALL_LANES])
            + 'a;
        let mut rng = crate::rng::SplitMix64::from_name("lane_bits_independent_of_width");
        let full = STRONG_FULL_MODEL;
        let mut unsettled = 0;
        for coefficients in [&[-0.21, 0.05, 8e-4, -6e-4, 0.012][..], &full[..8]] {
            let d = Distortion::from_slice(coefficients).unwrap();
            for _ in 0..200 {
                // Out to 0.6: some lanes stay unsettled after the pass's two steps.
                let t: [Vector2<f64>; LANES] = std::array::from_fn(|_| {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    d.distort(Vector2::new(a.cos(), a.sin()) * 0.6 * rng.uniform().sqrt())
                });
                let halves = |f: &Narrow| {
                    let (a, b) = (f(t[..4].try_into().unwrap()), f(t[4..].try_into().unwrap()));
                    ([a.0, b.0].concat(), [a.1, b.1].concat())
                };
                let (wide, narrow) = match &d.kernel {
                    Kernel::Polynomial(m) => (invert_lanes(m, &t), halves(&|h| invert_lanes(m, h))),
                    Kernel::Full(m, None) => (invert_lanes(m, &t), halves(&|h| invert_lanes(m, h))),
                    _ => unreachable!("{coefficients:?}"),
                };
                assert_eq!(wide.1[..], narrow.1[..], "{coefficients:?}: settled flags");
                unsettled += wide.1.iter().filter(|&&s| !s).count();
                for l in 0..LANES {
                    assert_eq!(
                        (wide.0[l].x.to_bits(), wide.0[l].y.to_bits()),
                        (narrow.0[l].x.to_bits(), narrow.0[l].y.to_bits()),
                        "{coefficients:?}: lane {l}"
                    );
                }
            }
        }
        assert!(
            unsettled > 0 && unsettled < 2 * 200 * LANES,
            "{unsettled} unsettled lanes"
        );
    }

    /// The fisheye's Newton start is the third-order series inverse of θ_d: its error falls
    /// as θ_d⁷ (halving θ_d divides it by ~2⁷), so ordinary angles need a step or two.
    #[test]
    fn the_fisheye_series_start_is_exact_to_seventh_order() {
        for k in [
            [0.05, -0.01, 0.003, -0.0005],
            [-0.2, 0.01, 0.0, 0.0],
            [0.3, 0.1, -0.05, 0.01],
        ] {
            let f = Fisheye::new(k);
            let error = |theta: f64| (f.series_start(f.theta_d(theta)) - theta).abs();
            for theta in [0.2, 0.1] {
                let ratio = error(theta) / error(theta / 2.0);
                assert!(
                    (90.0..180.0).contains(&ratio),
                    "{k:?} θ = {theta}: ratio {ratio}"
                );
            }
        }
    }

    #[test]
    fn bad_camera_matrices_are_rejected() {
        assert!(Camera::new(
            Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0),
            &[]
        )
        .is_err());
        assert!(Camera::new(
            Matrix3::new(1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 2.0),
            &[]
        )
        .is_err());
        assert!(matches!(
            Camera::new(Matrix3::identity(), &[0.1, 0.2, 0.3]),
            Err(Error::InvalidDistortion { len: 3 })
        ));
        assert!(matches!(
            Camera::fisheye(Matrix3::identity(), [0.1, f64::NAN, 0.0, 0.0]),
            Err(Error::NonFinite {
                what: "dist_coeffs",
                index: 1
            })
        ));
    }
}
