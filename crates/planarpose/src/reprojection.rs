//! Observations and the honest fit of a pose to them: RMS reprojection error and the in-front flag.
//!
//! One rule for points that are not in front of the camera, used by every sum of squared
//! reprojection errors in the crate (one accumulator, `Fit`): a point with z ≤ 0 (or a NaN z) makes the pose
//! not in front; a point behind the camera (z < 0) still contributes the distance of its
//! pinhole projection (its mirror image), so the error says how badly such a pose fits instead
//! of hiding the point; a point exactly on the camera plane (z = 0) has no projection, its
//! residual cannot be computed and the sum is +inf (so is a NaN sum). An infinite RMS is never
//! a result: the finishing check [`check_finite`] refuses it ([`crate::Error::PointOnCameraPlane`]
//! or [`crate::Error::Overflow`]), and the pose methods' candidate selection, which wants poses
//! in front, ranks a pose that is not in front last.

use crate::camera::Camera;
use crate::error::Result;
use crate::lanes::pairwise_sum;
use crate::plane::ModelPoints;
use crate::pose::{Candidate, Pose};
use nalgebra::{Vector2, Vector3};

/// What the image points are: pixels seen through a camera, or normalised coordinates.
#[derive(Debug, Clone, Copy)]
pub enum Observations<'a> {
    /// Pixel coordinates; reprojection errors are in pixels through the full camera model
    /// (intrinsics and distortion).
    Pixels {
        /// The camera that saw them.
        camera: &'a Camera,
        /// `(N, 2)` pixels.
        points: &'a [[f64; 2]],
    },
    /// Undistorted normalised coordinates; reprojection errors are in normalised units.
    Normalized(&'a [[f64; 2]]),
}

impl Observations<'_> {
    /// N, the number of points.
    pub fn len(&self) -> usize {
        match self {
            Observations::Pixels { points, .. } => points.len(),
            Observations::Normalized(p) => p.len(),
        }
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The undistorted normalised image points, written into `out` (cleared first): pixels go
    /// through the camera, normalised points are checked to be finite.
    pub fn normalized_points(&self, out: &mut Vec<Vector2<f64>>) -> Result<()> {
        match self {
            Observations::Pixels { camera, points } => camera.normalize_all(points, out),
            Observations::Normalized(points) => {
                crate::validate::check_finite_rows("image_points", points)?;
                out.clear();
                out.extend(points.iter().map(|p| Vector2::new(p[0], p[1])));
                Ok(())
            }
        }
    }

    /// Squared distance between observation `i` and the projection of camera-frame point `x`.
    #[inline]
    pub fn squared_error(&self, i: usize, x: &Vector3<f64>) -> f64 {
        let (proj, obs) = match self {
            Observations::Pixels { camera, points } => (camera.project(x), points[i]),
            Observations::Normalized(p) => (Vector2::new(x.x / x.z, x.y / x.z), p[i]),
        };
        (proj - Vector2::new(obs[0], obs[1])).norm_squared()
    }
}

/// Scores `pose` against the data: `rms = sqrt(mean_i ‖proj(R·Xᵢ + t) − obsᵢ‖²)` over every
/// point, and whether every point is strictly in front of the camera (z > 0), by the module's
/// rule for points not in front.
pub fn score(pose: &Pose, model: ModelPoints<'_>, obs: Observations<'_>) -> Candidate {
    let [c] = score_poses(&[*pose], model, obs);
    c
}

/// [`score`] for both candidates in one pass over the data (shared loads, and two independent
/// dependency chains for the CPU to overlap).
pub fn score_pair(
    poses: &[Pose; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> [Candidate; 2] {
    score_poses(poses, model, obs)
}

fn score_poses<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> [Candidate; K] {
    match obs {
        Observations::Pixels { camera, points } => score_pixels(poses, model, camera, points),
        Observations::Normalized(_) => score_with(poses, model, |i, x| obs.squared_error(i, x)),
    }
}

/// Lanes of [`score_lanes`]: two 256-bit registers of `f64`, for K poses × 8 / K points.
const SCORE_LANES: usize = 8;

/// [`score_poses`] of pixels: [`score_lanes`], the AVX2 build where the CPU has it (its
/// results bit for bit the portable build's: Rust never contracts to FMA, and the lane sums
/// are combined in one fixed order).
fn score_pixels<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    camera: &Camera,
    points: &[[f64; 2]],
) -> [Candidate; K] {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above, cached by std).
        return unsafe { score_pixels_avx2(poses, model, camera, points) };
    }
    score_pixels_portable(poses, model, camera, points)
}

/// [`score_pixels`] compiled for AVX2: the lane loops of [`score_lanes`] become 256-bit
/// instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn score_pixels_avx2<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    camera: &Camera,
    points: &[[f64; 2]],
) -> [Candidate; K] {
    score_pixels_portable(poses, model, camera, points)
}

/// The body of [`score_pixels`]: the lens model and the model's layout dispatched once, outside
/// the loop.
#[inline(always)]
fn score_pixels_portable<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    camera: &Camera,
    points: &[[f64; 2]],
) -> [Candidate; K] {
    if let Some(fisheye) = camera.fisheye_lanes() {
        return match model {
            ModelPoints::Planar(m) => score_lanes(poses, m, points, &fisheye),
            ModelPoints::Spatial(m) => score_lanes(poses, m, points, &fisheye),
        };
    }
    camera.with_projection(ScoreThrough {
        poses,
        model,
        points,
    })
}

/// The squared pixel errors of [`SCORE_LANES`] model points under their lanes' poses, and the
/// points' depths (camera-frame z): a camera's projection applied lane by lane.
trait LaneProjection {
    fn squared_errors<M: ModelRow>(
        &self,
        lanes: &LanePoses,
        m: &[M; SCORE_LANES],
        o: &[[f64; 2]; SCORE_LANES],
    ) -> ([f64; SCORE_LANES], [f64; SCORE_LANES]);
}

/// A camera's per-point projection (`Camera::with_projection`'s), lane by lane, in one loop
/// with the transform and the error.
struct PerPoint<'a, P>(&'a P);

impl<P: Fn(&Vector3<f64>) -> Vector2<f64>> LaneProjection for PerPoint<'_, P> {
    #[inline(always)]
    fn squared_errors<M: ModelRow>(
        &self,
        lanes: &LanePoses,
        m: &[M; SCORE_LANES],
        o: &[[f64; 2]; SCORE_LANES],
    ) -> ([f64; SCORE_LANES], [f64; SCORE_LANES]) {
        let (mut e, mut z) = ([0.0; SCORE_LANES], [0.0; SCORE_LANES]);
        for j in 0..SCORE_LANES {
            let x = m[j].transform(lanes, j);
            e[j] = ((self.0)(&x) - Vector2::new(o[j][0], o[j][1])).norm_squared();
            z[j] = x.z;
        }
        (e, z)
    }
}

/// The fisheye model: the transforms first, then `FisheyeLanes::project`'s staged loops.
impl LaneProjection for crate::camera::FisheyeLanes<'_> {
    #[inline(always)]
    fn squared_errors<M: ModelRow>(
        &self,
        lanes: &LanePoses,
        m: &[M; SCORE_LANES],
        o: &[[f64; 2]; SCORE_LANES],
    ) -> ([f64; SCORE_LANES], [f64; SCORE_LANES]) {
        let mut x = [Vector3::zeros(); SCORE_LANES];
        for j in 0..SCORE_LANES {
            x[j] = m[j].transform(lanes, j);
        }
        let px = self.project(&x);
        let (mut e, mut z) = ([0.0; SCORE_LANES], [0.0; SCORE_LANES]);
        for j in 0..SCORE_LANES {
            e[j] = (px[j] - Vector2::new(o[j][0], o[j][1])).norm_squared();
            z[j] = x[j].z;
        }
        (e, z)
    }
}

/// [`score_lanes`] through a camera's projection specialised to its lens model.
struct ScoreThrough<'a, const K: usize> {
    poses: &'a [Pose; K],
    model: ModelPoints<'a>,
    points: &'a [[f64; 2]],
}

impl<const K: usize> crate::camera::WithProjection for ScoreThrough<'_, K> {
    type Output = [Candidate; K];

    #[inline(always)]
    fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> [Candidate; K] {
        let project = PerPoint(&project);
        match self.model {
            ModelPoints::Planar(m) => score_lanes(self.poses, m, self.points, &project),
            ModelPoints::Spatial(m) => score_lanes(self.poses, m, self.points, &project),
        }
    }
}

/// A model point's row, `(x, y)` on z = 0 or `(x, y, z)`, and its camera-frame position under
/// the pose of lane `j` (the planar form skips the third column: IEEE forbids the compiler to
/// drop `r·0`).
trait ModelRow: Copy {
    fn transform(&self, p: &LanePoses, j: usize) -> Vector3<f64>;
}

impl ModelRow for [f64; 2] {
    #[inline(always)]
    fn transform(&self, p: &LanePoses, j: usize) -> Vector3<f64> {
        let (r, t) = (&p.r, &p.t);
        let (x, y) = (self[0], self[1]);
        Vector3::new(
            r[0][j] * x + r[1][j] * y + t[0][j],
            r[3][j] * x + r[4][j] * y + t[1][j],
            r[6][j] * x + r[7][j] * y + t[2][j],
        )
    }
}

impl ModelRow for [f64; 3] {
    #[inline(always)]
    fn transform(&self, p: &LanePoses, j: usize) -> Vector3<f64> {
        let (r, t) = (&p.r, &p.t);
        let (x, y, z) = (self[0], self[1], self[2]);
        Vector3::new(
            r[0][j] * x + r[1][j] * y + r[2][j] * z + t[0][j],
            r[3][j] * x + r[4][j] * y + r[5][j] * z + t[1][j],
            r[6][j] * x + r[7][j] * y + r[8][j] * z + t[2][j],
        )
    }
}

/// The poses of [`score_lanes`]' lanes: lane `j` holds pose `j / (SCORE_LANES / K)`; `r` row
/// major.
struct LanePoses {
    r: [[f64; SCORE_LANES]; 9],
    t: [[f64; SCORE_LANES]; 3],
}

/// The [`Fit`] of every pose to `model` seen at `pixels` through `project`. The K poses share
/// [`SCORE_LANES`] lanes, `P = SCORE_LANES / K` each: point `i` goes to lane `i % P` of every
/// pose, a padded last step adds nothing in its padding lanes, and each pose's `P` partial sums
/// are combined pairwise in one fixed order, so the bits are the same on every CPU. Plain
/// per-lane arrays in straight-line loops, so that the optimiser keeps the lanes in vector
/// registers; the projection is called per lane (a lens model whose map has a branch or a
/// library call, the fisheye's, stays scalar there).
#[inline(always)]
fn score_lanes<const K: usize, M: ModelRow>(
    poses: &[Pose; K],
    model: &[M],
    pixels: &[[f64; 2]],
    project: &impl LaneProjection,
) -> [Candidate; K] {
    const W: usize = SCORE_LANES;
    let per_pose = W / K;
    let n = model.len().min(pixels.len());
    let mut lanes = LanePoses {
        r: [[0.0; W]; 9],
        t: [[0.0; W]; 3],
    };
    for j in 0..W {
        let pose = &poses[(j / per_pose).min(K - 1)];
        for (e, row) in lanes.r.iter_mut().enumerate() {
            row[j] = pose.r[(e / 3, e % 3)];
        }
        for (e, row) in lanes.t.iter_mut().enumerate() {
            row[j] = pose.t[e];
        }
    }
    let mut sum = [0.0f64; W];
    let mut in_front = [true; W];
    // Full steps without a test per lane, then the padded rest.
    let full = n - n % per_pose;
    let mut start = 0;
    while start < full {
        let (m, o) = (
            &model[start..start + per_pose],
            &pixels[start..start + per_pose],
        );
        let rows: [M; W] = std::array::from_fn(|j| m[j % per_pose]);
        let px: [[f64; 2]; W] = std::array::from_fn(|j| o[j % per_pose]);
        score_step(
            &lanes,
            &rows,
            &px,
            [true; W],
            project,
            &mut sum,
            &mut in_front,
        );
        start += per_pose;
    }
    if full < n {
        let (m, o) = (&model[full..n], &pixels[full..n]);
        let last = n - full - 1;
        let rows: [M; W] = std::array::from_fn(|j| m[(j % per_pose).min(last)]);
        let px: [[f64; 2]; W] = std::array::from_fn(|j| o[(j % per_pose).min(last)]);
        let real: [bool; W] = std::array::from_fn(|j| j % per_pose <= last);
        score_step(&lanes, &rows, &px, real, project, &mut sum, &mut in_front);
    }
    let inv_n = 1.0 / n as f64;
    std::array::from_fn(|k| {
        let lanes = k * per_pose..(k + 1) * per_pose;
        let fit = Fit {
            sum: pairwise_sum(&sum[lanes.clone()]),
            in_front: in_front[lanes].iter().all(|&f| f),
        };
        let rms = (fit.sse() * inv_n).sqrt();
        Candidate {
            pose: poses[k],
            rms: if rms.is_nan() { f64::INFINITY } else { rms },
            in_front: fit.in_front,
        }
    })
}

/// One step of [`score_lanes`]: model points `m` seen at pixels `o`, lane by lane; the lanes
/// not `is_real` are padding and add nothing. A function, not a closure: a closure called from
/// two places is compiled out of line, and out of line it would lose the caller's AVX2.
#[inline(always)]
fn score_step<M: ModelRow>(
    lanes: &LanePoses,
    m: &[M; SCORE_LANES],
    o: &[[f64; 2]; SCORE_LANES],
    is_real: [bool; SCORE_LANES],
    project: &impl LaneProjection,
    sum: &mut [f64; SCORE_LANES],
    in_front: &mut [bool; SCORE_LANES],
) {
    let (e, z) = project.squared_errors(lanes, m, o);
    for j in 0..SCORE_LANES {
        // Fit::add_computed, lane by lane; padding lanes add nothing.
        let e = if z[j] == 0.0 { f64::INFINITY } else { e[j] };
        in_front[j] &= (z[j] > 0.0) | !is_real[j];
        sum[j] += if is_real[j] { e } else { 0.0 };
    }
}

fn score_with<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    squared_error: impl Fn(usize, &Vector3<f64>) -> f64,
) -> [Candidate; K] {
    let n = model.len();
    let mut fit = [Fit::EMPTY; K];
    let planar = matches!(model, ModelPoints::Planar(_));
    for i in 0..n {
        let p = model.point(i);
        let x: [Vector3<f64>; K] = std::array::from_fn(|k| {
            if planar {
                transform_planar(&poses[k], p.x, p.y)
            } else {
                poses[k].r * p + poses[k].t
            }
        });
        // Every candidate's error computed without a branch (a point on the camera plane gives
        // a value `add_computed` discards), so the K candidates run as K identical lanes.
        let e: [f64; K] = std::array::from_fn(|k| squared_error(i, &x[k]));
        for k in 0..K {
            fit[k].add_computed(&x[k], e[k]);
        }
    }
    let inv_n = 1.0 / n as f64;
    std::array::from_fn(|k| {
        let rms = (fit[k].sse() * inv_n).sqrt();
        Candidate {
            pose: poses[k],
            rms: if rms.is_nan() { f64::INFINITY } else { rms },
            in_front: fit[k].in_front,
        }
    })
}

/// `R·(x, y, 0) + t` without the third column (IEEE forbids the compiler to drop `r·0`).
#[inline(always)]
fn transform_planar(pose: &Pose, x: f64, y: f64) -> Vector3<f64> {
    let (r, t) = (&pose.r, &pose.t);
    Vector3::new(
        r[(0, 0)] * x + r[(0, 1)] * y + t.x,
        r[(1, 0)] * x + r[(1, 1)] * y + t.y,
        r[(2, 0)] * x + r[(2, 1)] * y + t.z,
    )
}

/// A sum of squared reprojection errors under the module's rule for points not in front of the
/// camera (see the module documentation): the one accumulator of every such sum in the crate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fit {
    sum: f64,
    /// Every point so far had z > 0 in the camera frame.
    pub(crate) in_front: bool,
}

impl Fit {
    /// No points yet.
    pub(crate) const EMPTY: Fit = Fit {
        sum: 0.0,
        in_front: true,
    };

    /// Adds the point at camera-frame position `x`, whose squared error `squared_error`
    /// computes (called only when the point has a projection, z ≠ 0).
    #[inline(always)]
    pub(crate) fn add(&mut self, x: &Vector3<f64>, squared_error: impl FnOnce() -> f64) {
        if !(x.z > 0.0) {
            self.in_front = false;
        }
        if x.z == 0.0 {
            self.sum = f64::INFINITY;
        } else {
            self.sum += squared_error();
        }
    }

    /// [`Fit::add`] with the squared error already computed, whatever it is for a point on the
    /// camera plane (it is then replaced by +inf, which is what `add` leaves in the sum): the
    /// same sum, without a branch.
    #[inline(always)]
    pub(crate) fn add_computed(&mut self, x: &Vector3<f64>, squared_error: f64) {
        self.in_front &= x.z > 0.0;
        self.sum += if x.z == 0.0 {
            f64::INFINITY
        } else {
            squared_error
        };
    }

    /// The sum of squared errors: +inf when a residual could not be computed (a point on the
    /// camera plane) or the sum is NaN.
    #[inline]
    pub(crate) fn sse(&self) -> f64 {
        if self.sum.is_nan() {
            f64::INFINITY
        } else {
            self.sum
        }
    }

    /// [`Fit::sse`] for a pose with every point in front of the camera, +inf otherwise: the
    /// selection criterion of closed forms that must return a pose in front.
    #[inline]
    pub(crate) fn in_front_sse(&self) -> f64 {
        if self.in_front {
            self.sse()
        } else {
            f64::INFINITY
        }
    }
}

/// The [`Fit`] of `pose` to canonical model points `u` (on z = 0) seen at undistorted
/// normalised image points `q` (same length): squared errors in normalised units.
pub(crate) fn canonical_fit(pose: &Pose, u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Fit {
    let mut fit = Fit::EMPTY;
    for (ui, qi) in u.iter().zip(q) {
        let x = transform_planar(pose, ui.x, ui.y);
        fit.add(&x, || {
            (Vector2::new(x.x / x.z, x.y / x.z) - qi).norm_squared()
        });
    }
    fit
}

pub use crate::validate::check_finite;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use nalgebra::Matrix3;

    /// A camera looking along +z from `(0, 0, −t_z)` at the plane z = 0 of the object, with the
    /// object plane tilted about y so that the points with x > 2 are behind the camera.
    fn tilted(t_z: f64) -> Pose {
        // R maps (x, y, 0) to (x·c, y, −x·s): z_cam = t_z − x·s.
        let (s, c) = (0.5f64.sin(), 0.5f64.cos());
        Pose::new(
            Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            Vector3::new(0.0, 0.0, t_z),
        )
    }

    #[test]
    fn one_rule_for_points_not_in_front() {
        let pose = tilted(1.0);
        let s = 0.5f64.sin();
        let q = [Vector2::new(0.01, 0.02); 3];
        // In front, behind (mirror projection) and on the camera plane (x = t_z / s).
        let u = [
            Vector2::new(0.1, 0.2),
            Vector2::new(3.0, 0.2),
            Vector2::new(1.0 / s, 0.2),
        ];
        let mirror = {
            let x = pose.transform(&Vector3::new(3.0, 0.2, 0.0));
            assert!(x.z < 0.0);
            (Vector2::new(x.x / x.z, x.y / x.z) - q[1]).norm_squared()
        };
        let front = canonical_fit(&pose, &u[..1], &q[..1]);
        assert!(front.in_front && front.sse().is_finite());
        let behind = canonical_fit(&pose, &u[..2], &q[..2]);
        assert!(!behind.in_front);
        assert_eq!(
            behind.sse(),
            front.sse() + mirror,
            "z < 0 counts its mirror image"
        );
        assert_eq!(behind.in_front_sse(), f64::INFINITY);
        let x = pose.transform(&Vector3::new(u[2].x, u[2].y, 0.0));
        assert_eq!(
            x.z, 0.0,
            "the third point must lie on the camera plane exactly"
        );
        let on_plane = canonical_fit(&pose, &u, &q);
        assert!(!on_plane.in_front);
        assert_eq!(
            on_plane.sse(),
            f64::INFINITY,
            "no projection: the sum is +inf"
        );

        // The user-frame score follows the same rule, and the finishing check refuses +inf.
        let model: Vec<[f64; 2]> = u.iter().map(|p| [p.x, p.y]).collect();
        let obs: Vec<[f64; 2]> = q.iter().map(|p| [p.x, p.y]).collect();
        let c = score(
            &pose,
            ModelPoints::Planar(&model[..2]),
            Observations::Normalized(&obs[..2]),
        );
        assert!(!c.in_front);
        assert_eq!(c.rms, (behind.sse() / 2.0).sqrt());
        assert!(
            check_finite(&c).is_ok(),
            "a finite RMS behind the camera is a result"
        );
        let c = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs),
        );
        assert_eq!(c.rms, f64::INFINITY);
        assert!(matches!(check_finite(&c), Err(Error::PointOnCameraPlane)));
    }

    #[test]
    fn nan_sums_are_infinite() {
        let mut fit = Fit::EMPTY;
        fit.add(&Vector3::new(0.0, 0.0, 1.0), || f64::NAN);
        assert_eq!(fit.sse(), f64::INFINITY);
        let mut fit = Fit::EMPTY;
        fit.add(&Vector3::new(0.0, 0.0, f64::NAN), || 1.0);
        assert!(!fit.in_front, "a NaN depth is not in front");
    }

    #[test]
    fn canonical_fit_is_the_normalised_score() {
        let pose = tilted(4.0);
        let u: Vec<Vector2<f64>> = (0..7)
            .map(|i| Vector2::new((i as f64 * 0.7).sin(), (i as f64 * 1.3).cos()))
            .collect();
        let q: Vec<Vector2<f64>> = (0..7)
            .map(|i| Vector2::new(0.01 * i as f64, -0.02 * i as f64))
            .collect();
        let model: Vec<[f64; 2]> = u.iter().map(|p| [p.x, p.y]).collect();
        let obs: Vec<[f64; 2]> = q.iter().map(|p| [p.x, p.y]).collect();
        let c = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs),
        );
        let fit = canonical_fit(&pose, &u, &q);
        assert!(c.in_front && fit.in_front);
        assert_eq!(c.rms, (fit.sse() / 7.0).sqrt());
    }

    /// The cameras of the lane tests: every lens kernel.
    fn lane_test_cameras() -> Vec<Camera> {
        let k = Matrix3::new(800.0, 1.5, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
        let full = [
            0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04, 1e-3, -2e-4, 8e-4, 1e-4, 0.01,
            -0.008,
        ];
        let mut cams: Vec<Camera> = [
            &[][..],
            &[-0.21, 0.05, 8e-4, -6e-4, 0.012],
            &full[..8],
            &full,
        ]
        .iter()
        .map(|d| Camera::new(k, d).unwrap())
        .collect();
        cams.push(Camera::fisheye(k, [0.05, -0.01, 0.003, -0.0005]).unwrap());
        cams
    }

    /// Two poses, the model points on z = 0 and slightly off it, and the pixels of the latter.
    type LaneScene = ([Pose; 2], Vec<[f64; 2]>, Vec<[f64; 3]>, Vec<[f64; 2]>);

    /// Seeded poses of a 0.2-wide target about 0.7 in front, and its points and noisy pixels.
    fn lane_test_scene(rng: &mut crate::rng::SplitMix64, cam: &Camera, n: usize) -> LaneScene {
        let pose = |rng: &mut crate::rng::SplitMix64| {
            let r = nalgebra::Rotation3::from_euler_angles(
                rng.range(-0.5, 0.5),
                rng.range(-0.5, 0.5),
                rng.range(-3.0, 3.0),
            );
            Pose::new(
                *r.matrix(),
                Vector3::new(
                    rng.range(-0.1, 0.1),
                    rng.range(-0.1, 0.1),
                    rng.range(0.5, 1.0),
                ),
            )
        };
        let poses = [pose(rng), pose(rng)];
        let planar: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)])
            .collect();
        let spatial: Vec<[f64; 3]> = planar
            .iter()
            .map(|p| [p[0], p[1], rng.range(-0.01, 0.01)])
            .collect();
        let pixels = spatial
            .iter()
            .map(|p| {
                let x = cam.project(&poses[0].transform(&Vector3::new(p[0], p[1], p[2])));
                [x.x + rng.range(-1.0, 1.0), x.y + rng.range(-1.0, 1.0)]
            })
            .collect();
        (poses, planar, spatial, pixels)
    }

    #[test]
    fn lane_scores_are_the_sequential_sums_to_rounding() {
        let mut rng = crate::rng::SplitMix64::from_name("lane_scores_sequential");
        for cam in lane_test_cameras() {
            for n in [4usize, 5, 7, 8, 9, 13, 100, 203] {
                let (poses, planar, spatial, pixels) = lane_test_scene(&mut rng, &cam, n);
                for model in [ModelPoints::Planar(&planar), ModelPoints::Spatial(&spatial)] {
                    let obs = Observations::Pixels {
                        camera: &cam,
                        points: &pixels,
                    };
                    let lanes = score_pair(&poses, model, obs);
                    let one = score(&poses[1], model, obs);
                    let sequential = score_with(&poses, model, |i, x| obs.squared_error(i, x));
                    for (k, (a, b)) in lanes.iter().zip(&sequential).enumerate() {
                        assert!(
                            (a.rms - b.rms).abs() <= 1e-14 * b.rms,
                            "n {n} pose {k}: {} vs {}",
                            a.rms,
                            b.rms
                        );
                        assert_eq!(a.in_front, b.in_front);
                        assert_eq!(a.pose, b.pose);
                    }
                    assert!((one.rms - sequential[1].rms).abs() <= 1e-14 * sequential[1].rms);
                    assert!(
                        lanes[0].rms > 0.1 && lanes[0].rms < 100.0,
                        "{}",
                        lanes[0].rms
                    );
                }
            }
        }
    }

    #[test]
    fn lane_scores_follow_the_rule_for_points_not_in_front() {
        let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
        for cam in [
            Camera::new(k, &[]).unwrap(),
            Camera::new(k, &[-0.21, 0.05, 8e-4, -6e-4, 0.012]).unwrap(),
        ] {
            let pose = tilted(1.0);
            let s = 0.5f64.sin();
            // In front, behind, in front, then (last, in the padded step) on the camera plane.
            let model = [
                [0.1, 0.2],
                [3.0, 0.2],
                [-0.3, 0.1],
                [0.2, -0.1],
                [1.0 / s, 0.2],
            ];
            let pixels = [[320.0, 240.0]; 5];
            let obs = Observations::Pixels {
                camera: &cam,
                points: &pixels,
            };
            let sequential = |m: &[[f64; 2]]| {
                score_with(&[pose], ModelPoints::Planar(m), |i, x| {
                    obs.squared_error(i, x)
                })[0]
            };
            let front = score(&pose, ModelPoints::Planar(&[model[0], model[2]]), obs);
            assert!(front.in_front && front.rms.is_finite());
            for m in [&model[..2], &model[..4]] {
                let (a, b) = (score(&pose, ModelPoints::Planar(m), obs), sequential(m));
                assert!(!a.in_front, "a point behind the camera");
                assert!((a.rms - b.rms).abs() <= 1e-14 * b.rms && a.rms.is_finite());
            }
            let on_plane = score(&pose, ModelPoints::Planar(&model), obs);
            assert!(!on_plane.in_front);
            assert_eq!(on_plane.rms, f64::INFINITY);
            assert_eq!(sequential(&model).rms, f64::INFINITY);
        }
    }

    #[test]
    fn the_avx2_scores_are_the_portable_ones_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let mut rng = crate::rng::SplitMix64::from_name("avx2_scores_bit_for_bit");
            for cam in lane_test_cameras() {
                for n in [4usize, 5, 6, 7, 8, 11, 64, 203] {
                    let (poses, planar, spatial, pixels) = lane_test_scene(&mut rng, &cam, n);
                    for model in [ModelPoints::Planar(&planar), ModelPoints::Spatial(&spatial)] {
                        let portable = score_pixels_portable(&poses, model, &cam, &pixels);
                        // SAFETY: AVX2 was detected above.
                        let avx2 = unsafe { score_pixels_avx2(&poses, model, &cam, &pixels) };
                        assert_eq!(portable, avx2, "n {n}");
                        let portable = score_pixels_portable(&[poses[0]], model, &cam, &pixels);
                        // SAFETY: as above.
                        let avx2 = unsafe { score_pixels_avx2(&[poses[0]], model, &cam, &pixels) };
                        assert_eq!(portable, avx2, "n {n}, one pose");
                    }
                }
            }
        }
    }
}
