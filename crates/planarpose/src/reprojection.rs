//! Observations and the honest fit of a pose to them: RMS reprojection error and the in-front flag.

use crate::camera::Camera;
use crate::error::Result;
use crate::plane::ModelPoints;
use crate::pose::{Candidate, Pose};
use nalgebra::{Vector2, Vector3};

/// What the image points are: pixels seen through a camera, or normalised coordinates.
#[derive(Debug, Clone, Copy)]
pub enum Observations<'a> {
    /// Pixel coordinates; reprojection errors are in pixels through the full camera model
    /// (intrinsics and distortion).
    Pixels {
        camera: &'a Camera,
        points: &'a [[f64; 2]],
    },
    /// Undistorted normalised coordinates; reprojection errors are in normalised units.
    Normalized(&'a [[f64; 2]]),
}

impl Observations<'_> {
    pub fn len(&self) -> usize {
        match self {
            Observations::Pixels { points, .. } => points.len(),
            Observations::Normalized(p) => p.len(),
        }
    }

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
/// point, and whether every point is strictly in front of the camera (z > 0).
///
/// The rule for points not in front: a point with z ≤ 0 makes `in_front` false; a point behind
/// the camera (z < 0) still contributes the distance of its pinhole projection (its mirror
/// image), so the RMS says how badly such a candidate fits instead of hiding the point; a point
/// exactly on the camera plane (z = 0) has no projection and makes the RMS +inf (the finishing
/// check [`check_finite`] then refuses the result with [`Error::PointOnCameraPlane`]).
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
    // Fast path: pixels through a camera without distortion (the test hoisted out of the loop).
    if let Observations::Pixels { camera, points } = obs {
        if camera.distortion.is_zero() {
            let k = &camera.k;
            let (k00, k01, k02, k11, k12) = (k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]);
            return score_with(poses, model, |i, x| {
                let iz = 1.0 / x.z;
                let (px, py) = (x.x * iz, x.y * iz);
                let dx = k00 * px + k01 * py + k02 - points[i][0];
                let dy = k11 * py + k12 - points[i][1];
                dx * dx + dy * dy
            });
        }
    }
    score_with(poses, model, |i, x| obs.squared_error(i, x))
}

fn score_with<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    squared_error: impl Fn(usize, &Vector3<f64>) -> f64,
) -> [Candidate; K] {
    let n = model.len();
    let mut sum = [0.0f64; K];
    let mut in_front = [true; K];
    let planar = matches!(model, ModelPoints::Planar(_));
    for i in 0..n {
        let p = model.point(i);
        for k in 0..K {
            let (r, t) = (&poses[k].r, &poses[k].t);
            // z = 0 model points: skip the third column (IEEE forbids the compiler to drop x·0).
            let x = if planar {
                Vector3::new(
                    r[(0, 0)] * p.x + r[(0, 1)] * p.y + t.x,
                    r[(1, 0)] * p.x + r[(1, 1)] * p.y + t.y,
                    r[(2, 0)] * p.x + r[(2, 1)] * p.y + t.z,
                )
            } else {
                r * p + t
            };
            if x.z <= 0.0 {
                in_front[k] = false;
            }
            if x.z == 0.0 {
                sum[k] = f64::INFINITY;
                continue;
            }
            sum[k] += squared_error(i, &x);
        }
    }
    let inv_n = 1.0 / n as f64;
    std::array::from_fn(|k| {
        let rms = (sum[k] * inv_n).sqrt();
        Candidate {
            pose: poses[k],
            rms: if rms.is_nan() { f64::INFINITY } else { rms },
            in_front: in_front[k],
        }
    })
}

pub use crate::validate::check_finite;
