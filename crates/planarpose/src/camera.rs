//! Pinhole intrinsics and OpenCV's lens distortion model (4, 5, 8, 12 or 14 coefficients).
//!
//! Pixels → normalised coordinates happens here, once, before any solver runs; the solvers work
//! in undistorted normalised coordinates only.

use crate::error::{Error, Result};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// OpenCV's distortion coefficients, in OpenCV's order:
/// `k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [τx τy]]]]`. Missing trailing coefficients are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distortion {
    coeffs: [f64; 14],
    /// Every coefficient is zero: projection and normalisation skip the model (read per point,
    /// so it is cached rather than recomputed from the 14 coefficients).
    zero: bool,
    /// Precomputed tilt projection (identity unless τx or τy is non-zero).
    tilt: Matrix3<f64>,
    tilt_inv: Matrix3<f64>,
    has_tilt: bool,
}

impl Default for Distortion {
    fn default() -> Self {
        Distortion {
            coeffs: [0.0; 14],
            zero: true,
            tilt: Matrix3::identity(),
            tilt_inv: Matrix3::identity(),
            has_tilt: false,
        }
    }
}

impl Distortion {
    /// From an OpenCV coefficient vector of length 0, 4, 5, 8, 12 or 14.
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
        let (tx, ty) = (coeffs[12], coeffs[13]);
        let has_tilt = tx != 0.0 || ty != 0.0;
        // The tilt projection costs four trig calls: only build it when it is used.
        let (tilt, tilt_inv) = if has_tilt {
            let t = tilt_projection(tx, ty);
            let ti = t
                .try_inverse()
                .ok_or(Error::InvalidDistortion { len: d.len() })?;
            (t, ti)
        } else {
            (Matrix3::identity(), Matrix3::identity())
        };
        Ok(Distortion {
            coeffs,
            zero: coeffs.iter().all(|&c| c == 0.0),
            tilt,
            tilt_inv,
            has_tilt,
        })
    }

    /// OpenCV's 14 coefficients, zero-padded.
    pub fn coefficients(&self) -> &[f64; 14] {
        &self.coeffs
    }

    /// True when every coefficient is zero (the fast path: no iteration).
    pub fn is_zero(&self) -> bool {
        self.zero
    }

    /// Applies the distortion to an undistorted normalised point `(x, y)`.
    #[inline]
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        let k = &self.coeffs;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial =
            (1.0 + k[0] * r2 + k[1] * r4 + k[4] * r6) / (1.0 + k[5] * r2 + k[6] * r4 + k[7] * r6);
        let xd =
            x * radial + 2.0 * k[2] * x * y + k[3] * (r2 + 2.0 * x * x) + k[8] * r2 + k[9] * r4;
        let yd =
            y * radial + k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * x * y + k[10] * r2 + k[11] * r4;
        if self.has_tilt {
            let v = self.tilt * Vector3::new(xd, yd, 1.0);
            Vector2::new(v.x / v.z, v.y / v.z)
        } else {
            Vector2::new(xd, yd)
        }
    }

    /// Inverts [`Distortion::distort`]: fixed-point iteration (OpenCV's scheme) to a rough answer,
    /// then Newton steps until the forward model reproduces the input to rounding.
    pub fn undistort(&self, pd: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        let target = if self.has_tilt {
            let v = self.tilt_inv * Vector3::new(pd.x, pd.y, 1.0);
            Vector2::new(v.x / v.z, v.y / v.z)
        } else {
            pd
        };
        let without_tilt = Distortion {
            has_tilt: false,
            ..*self
        };
        let k = &self.coeffs;
        let scale = 1.0 + target.norm();
        let mut p = target;
        for _ in 0..20 {
            let (x, y) = (p.x, p.y);
            let r2 = x * x + y * y;
            let r4 = r2 * r2;
            let r6 = r4 * r2;
            let icdist = (1.0 + k[5] * r2 + k[6] * r4 + k[7] * r6)
                / (1.0 + k[0] * r2 + k[1] * r4 + k[4] * r6);
            if !icdist.is_finite() || icdist <= 0.0 {
                break;
            }
            let dx = 2.0 * k[2] * x * y + k[3] * (r2 + 2.0 * x * x) + k[8] * r2 + k[9] * r4;
            let dy = k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * x * y + k[10] * r2 + k[11] * r4;
            p = Vector2::new((target.x - dx) * icdist, (target.y - dy) * icdist);
        }
        if !(p.x.is_finite() && p.y.is_finite()) {
            p = target;
        }
        // Newton on f(p) = distort(p) - target with a central-difference Jacobian.
        for _ in 0..50 {
            let f = without_tilt.distort(p) - target;
            if f.norm() <= 4.0 * f64::EPSILON * scale {
                return Ok(p);
            }
            let h = 1e-6 * (1.0 + p.norm());
            let jx = (without_tilt.distort(p + Vector2::new(h, 0.0))
                - without_tilt.distort(p - Vector2::new(h, 0.0)))
                / (2.0 * h);
            let jy = (without_tilt.distort(p + Vector2::new(0.0, h))
                - without_tilt.distort(p - Vector2::new(0.0, h)))
                / (2.0 * h);
            let j = Matrix2::from_columns(&[jx, jy]);
            let step = match j.try_inverse() {
                Some(ji) => ji * f,
                None => break,
            };
            p -= step;
            if !(p.x.is_finite() && p.y.is_finite()) {
                break;
            }
            if step.norm() <= f64::EPSILON * (1.0 + p.norm()) {
                let f = without_tilt.distort(p) - target;
                if f.norm() <= 1e-12 * scale {
                    return Ok(p);
                }
            }
        }
        let f = without_tilt.distort(p) - target;
        if p.x.is_finite() && p.y.is_finite() && f.norm() <= 1e-12 * scale {
            Ok(p)
        } else {
            Err(Error::UndistortionFailed { index })
        }
    }
}

/// OpenCV's tilted-sensor projection (the τx, τy coefficients).
fn tilt_projection(tau_x: f64, tau_y: f64) -> Matrix3<f64> {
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
    proj_z * rxy
}

/// A calibrated pinhole camera: intrinsic matrix `K` (with optional skew) and lens distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, in pixels.
    pub k: Matrix3<f64>,
    pub distortion: Distortion,
    k_inv: Matrix3<f64>,
}

impl Camera {
    /// From a 3×3 row-major camera matrix and OpenCV distortion coefficients (may be empty).
    pub fn new(k: Matrix3<f64>, dist: &[f64]) -> Result<Self> {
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
        let k_inv = Matrix3::new(
            1.0 / fx,
            -s / (fx * fy),
            (s * cy - cx * fy) / (fx * fy),
            0.0,
            1.0 / fy,
            -cy / fy,
            0.0,
            0.0,
            1.0,
        );
        Ok(Camera {
            k,
            distortion: Distortion::from_slice(dist)?,
            k_inv,
        })
    }

    /// Pixel → undistorted normalised coordinates.
    #[inline]
    pub fn normalize(&self, px: Vector2<f64>, index: usize) -> Result<Vector2<f64>> {
        let ki = &self.k_inv;
        let d = Vector2::new(
            ki[(0, 0)] * px.x + ki[(0, 1)] * px.y + ki[(0, 2)],
            ki[(1, 1)] * px.y + ki[(1, 2)],
        );
        if self.distortion.is_zero() {
            Ok(d)
        } else {
            self.distortion.undistort(d, index)
        }
    }

    /// Undistorted normalised coordinates → pixels.
    #[inline]
    pub fn denormalize(&self, p: Vector2<f64>) -> Vector2<f64> {
        let pd = if self.distortion.is_zero() {
            p
        } else {
            self.distortion.distort(p)
        };
        let k = &self.k;
        Vector2::new(
            k[(0, 0)] * pd.x + k[(0, 1)] * pd.y + k[(0, 2)],
            k[(1, 1)] * pd.y + k[(1, 2)],
        )
    }

    /// Projects a point in camera coordinates to pixels (z must be non-zero).
    #[inline]
    pub fn project(&self, x: &Vector3<f64>) -> Vector2<f64> {
        self.denormalize(Vector2::new(x.x / x.z, x.y / x.z))
    }

    /// Normalises every pixel of `pixels` into `out` (cleared first).
    pub fn normalize_all(&self, pixels: &[[f64; 2]], out: &mut Vec<Vector2<f64>>) -> Result<()> {
        out.clear();
        out.reserve(pixels.len());
        // The distortion test once, not per point (it reads 14 coefficients).
        let undistorted = self.distortion.is_zero();
        let ki = &self.k_inv;
        for (i, p) in pixels.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(Error::NonFinite {
                    what: "image_points",
                    index: i,
                });
            }
            let d = Vector2::new(
                ki[(0, 0)] * p[0] + ki[(0, 1)] * p[1] + ki[(0, 2)],
                ki[(1, 1)] * p[1] + ki[(1, 2)],
            );
            out.push(if undistorted {
                d
            } else {
                self.distortion.undistort(d, i)?
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
