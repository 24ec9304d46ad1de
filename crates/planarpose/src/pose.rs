//! Poses, pose candidates and the rotation-vector conversions.
//!
//! A pose maps object coordinates to camera coordinates: `X_c = R·X_o + t`, with the camera's
//! x axis right, y down and z forward (OpenCV's convention).

use nalgebra::{Matrix3, Vector3};

/// A rigid transform from the object (model) frame to the camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation, a proper orthonormal 3×3 matrix (det +1).
    pub r: Matrix3<f64>,
    /// Translation, in the units of the object points.
    pub t: Vector3<f64>,
}

impl Pose {
    /// The pose `X_c = r·X_o + t` (`r` a rotation; not checked).
    pub fn new(r: Matrix3<f64>, t: Vector3<f64>) -> Self {
        Pose { r, t }
    }

    /// The identity transform.
    pub fn identity() -> Self {
        Pose {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    /// `R·x + t`.
    #[inline]
    pub fn transform(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x + self.t
    }

    /// The rotation as a Rodrigues vector (axis × angle in radians), exact at 180°.
    pub fn rvec(&self) -> Vector3<f64> {
        rotation_to_rvec(&self.r)
    }

    /// The pose of the same rigid body seen through a change of object frame:
    /// if `X_o = F·X_f` (F maps frame f to the object frame) this returns the pose of frame f.
    pub fn compose(&self, inner: &Pose) -> Pose {
        Pose {
            r: self.r * inner.r,
            t: self.r * inner.t + self.t,
        }
    }

    /// Angle in radians of the rotation `self.rᵀ·other.r`.
    pub fn rotation_distance(&self, other: &Pose) -> f64 {
        rotation_angle(&(self.r.transpose() * other.r))
    }
}

/// One pose hypothesis with its fit to the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Object → camera.
    pub pose: Pose,
    /// Root-mean-square reprojection error: the square root of the mean over points of the
    /// squared distance between observed and projected point. In pixels when the problem was
    /// given in pixels, in normalised image units when it was given in normalised coordinates.
    pub rms: f64,
    /// True when every model point lies strictly in front of the camera (z > 0) under this pose.
    pub in_front: bool,
}

/// The two IPPE candidates, best (lowest RMS) first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Both candidates, the lower RMS first.
    pub candidates: [Candidate; 2],
    /// Largest distance of a 3D model point from the plane fitted to them, relative to their
    /// RMS in-plane spread (the quantity `plane_tolerance` bounds); 0 for 2D model points,
    /// points at one z, and squares.
    pub plane_deviation: f64,
}

impl Solution {
    /// The candidate with the lower RMS reprojection error.
    pub fn best(&self) -> &Candidate {
        &self.candidates[0]
    }

    /// The alternative: the other branch of the two-fold ambiguity.
    pub fn alternative(&self) -> &Candidate {
        &self.candidates[1]
    }

    /// RMS of the second candidate over RMS of the first (≥ 1), always finite. Near 1 the data
    /// cannot tell the two poses apart; `f64::MAX` when the best fits exactly (RMS 0) and the
    /// other does not, or when the ratio overflows; 1 when both are exact.
    pub fn ambiguity(&self) -> f64 {
        let (a, b) = (self.candidates[0].rms, self.candidates[1].rms);
        if a > 0.0 {
            (b / a).min(f64::MAX)
        } else if b > 0.0 {
            f64::MAX
        } else {
            1.0
        }
    }
}

/// Sorts candidates by RMS, stable, so equal errors keep their order.
pub fn sort_candidates(c: &mut [Candidate]) {
    c.sort_by(|a, b| a.rms.total_cmp(&b.rms));
}

/// `[v]ₓ`, the cross-product matrix.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rodrigues' formula: rotation of `|rvec|` radians about `rvec`.
pub fn rvec_to_rotation(rvec: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = rvec.norm_squared();
    let k = skew(rvec);
    if theta2 < 1e-16 {
        // Taylor expansion keeps full precision for tiny angles.
        return Matrix3::identity() + k + 0.5 * k * k;
    }
    let theta = theta2.sqrt();
    let a = theta.sin() / theta;
    let b = (1.0 - theta.cos()) / theta2;
    Matrix3::identity() + a * k + b * k * k
}

/// Angle of a rotation matrix in [0, π], accurate near 0 and near π (uses both the sine and
/// cosine parts instead of `acos` of the trace alone).
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        )
        .norm();
    let c = 0.5 * (r.trace() - 1.0);
    s.atan2(c)
}

/// Inverse of [`rvec_to_rotation`]: the rotation vector of angle in [0, π], correct at 180°.
pub fn rotation_to_rvec(r: &Matrix3<f64>) -> Vector3<f64> {
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let s = 0.5 * w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    if c > -0.5 {
        // Away from π the antisymmetric part determines the axis well.
        if s < 1e-300 {
            return Vector3::zeros();
        }
        return w * (theta / (2.0 * s));
    }
    // Near π: the symmetric part R + Rᵀ = 2cI + 2(1-c)kkᵀ gives the axis; take its largest column
    // and fix the sign from the antisymmetric part (which carries sinθ·k).
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
    let one_minus_c = 1.0 - c;
    let d = Vector3::new(b[(0, 0)], b[(1, 1)], b[(2, 2)]);
    let i = d.imax();
    let mut axis: Vector3<f64> = b.column(i).into_owned();
    axis /= (d[i] * one_minus_c).sqrt().max(f64::MIN_POSITIVE);
    axis.normalize_mut();
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// The nearest rotation (Frobenius norm) to a 3×3 matrix, with det +1.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    u * d * vt
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rvec_round_trip_including_180_degrees() {
        let axes = [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.3, -0.4, 0.866).normalize(),
            Vector3::new(-1.0, 1.0, 1.0).normalize(),
        ];
        for axis in axes {
            for &theta in &[
                0.0,
                1e-12,
                1e-6,
                0.5,
                2.0,
                3.0,
                std::f64::consts::PI - 1e-9,
                std::f64::consts::PI,
            ] {
                let r = rvec_to_rotation(&(axis * theta));
                let back = rotation_to_rvec(&r);
                let r2 = rvec_to_rotation(&back);
                assert!((r - r2).norm() < 1e-12, "theta {theta} axis {axis:?}");
                assert!((back.norm() - theta).abs() < 1e-9, "theta {theta}");
            }
        }
    }
}
