//! Hartley's isotropic normalisation: translate to the centroid, scale to RMS radius √2.

use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector2};

/// `p' = scale·(p − centroid)`.
#[derive(Debug, Clone, Copy)]
pub struct Normalization {
    /// Centroid of the points, in their units.
    pub centroid: Vector2<f64>,
    /// `√2 / RMS distance from the centroid`, per unit of the points.
    pub scale: f64,
}

impl Normalization {
    /// Two passes (centroid, then centred spread) so that a far-off, tightly clustered set keeps
    /// its digits. Fails when every point coincides (relative to the centroid's magnitude).
    pub fn of(p: &[Vector2<f64>]) -> Result<Self> {
        let (c, ss) = centred_moments(p);
        let n = p.len() as f64;
        let rms = (ss / n).sqrt();
        // Relative to the centroid only: model points in any unit (a 1e-20 wide target is fine).
        if !(rms > 1e-14 * c.norm()) || !(rms > 0.0) || !rms.is_finite() {
            return Err(Error::DegenerateHomography);
        }
        Ok(Normalization {
            centroid: c,
            scale: std::f64::consts::SQRT_2 / rms,
        })
    }

    /// The normalised point `scale·(p − centroid)`.
    #[inline]
    pub fn apply(&self, p: &Vector2<f64>) -> Vector2<f64> {
        (p - self.centroid) * self.scale
    }

    /// The matrix of [`Normalization::apply`].
    pub fn matrix(&self) -> Matrix3<f64> {
        let s = self.scale;
        Matrix3::new(
            s,
            0.0,
            -s * self.centroid.x,
            0.0,
            s,
            -s * self.centroid.y,
            0.0,
            0.0,
            1.0,
        )
    }

    /// The inverse of [`Normalization::matrix`].
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        let s = 1.0 / self.scale;
        Matrix3::new(
            s,
            0.0,
            self.centroid.x,
            0.0,
            s,
            self.centroid.y,
            0.0,
            0.0,
            1.0,
        )
    }
}

/// Mean and centred sum of squares `Σ‖pᵢ − p̄‖²` in one pass, accumulated about the first point:
/// with the shift inside the set the subtraction `Σ‖pᵢ − p₀‖² − ‖Σ(pᵢ − p₀)‖²/n` loses at most
/// a factor n of precision, however far the set lies from the origin.
pub fn centred_moments(p: &[Vector2<f64>]) -> (Vector2<f64>, f64) {
    let n = p.len() as f64;
    let p0 = p.first().copied().unwrap_or_else(Vector2::zeros);
    let (mut sx, mut sy, mut ss) = (0.0, 0.0, 0.0);
    for x in p {
        let (dx, dy) = (x.x - p0.x, x.y - p0.y);
        sx += dx;
        sy += dy;
        ss += dx * dx + dy * dy;
    }
    let centred = (ss - (sx * sx + sy * sy) / n).max(0.0);
    (Vector2::new(p0.x + sx / n, p0.y + sy / n), centred)
}

/// An affine normalisation `p' = W·(p − centroid)`, `W = diag(1/√λ₁, 1/√λ₂)·Eᵀ` with `E` the
/// principal axes and `λ` the principal variances: the normalised set has unit variance along
/// every direction (RMS radius √2, as Hartley's).
///
/// Used by the linear estimators on the model side (and on both sides of the four-point closed
/// form). Isotropic scaling keeps an elongated set elongated, and the homography systems built
/// from it carry its aspect ratio squared or cubed into their conditioning (a 1:200 target gave
/// Harker–O'Leary a 64° wrong pose, a 1:1000 one left ~1e-7 of it in rounding); whitened, every
/// target is as well spread as a square. For well-spread targets `W` is Hartley's `√2/rms` up to
/// a rotation and a few per cent of anisotropy; rotations leave the estimators unchanged, and the
/// model points are exact in the noise model, so the weighting of image residuals is unchanged
/// to first order. `W` and `W⁻¹` are built from the same factors (no determinant), so they are
/// inverse to rounding however elongated the set.
#[derive(Debug, Clone, Copy)]
pub struct Whitening {
    /// Centroid of the points, in their units.
    pub centroid: Vector2<f64>,
    /// Unit principal direction of the larger variance, `(c, s)`; the other is `(−s, c)`.
    axis: Vector2<f64>,
    /// `1/√λ₁`, `1/√λ₂`.
    scale: Vector2<f64>,
}

impl Whitening {
    /// Fails when the points are collinear or coincident (relative to their spread and centroid).
    ///
    /// One pass: the first and second moments about the first point (inside the set, so the
    /// centring `Σdᵢdᵢᵀ − n·d̄d̄ᵀ` loses at most a factor n of precision however far the set lies
    /// from the origin, as in [`centred_moments`]).
    pub fn of(p: &[Vector2<f64>]) -> Result<Self> {
        let n = p.len() as f64;
        let p0 = p.first().copied().unwrap_or_else(Vector2::zeros);
        let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for x in p {
            let (dx, dy) = (x.x - p0.x, x.y - p0.y);
            sx += dx;
            sy += dy;
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        let (mx, my) = (sx / n, sy / n);
        let c = Vector2::new(p0.x + mx, p0.y + my);
        let (a, b, d) = (
            (sxx - sx * mx).max(0.0) / n,
            (sxy - sx * my) / n,
            (syy - sy * my).max(0.0) / n,
        );
        let ms = a + d;
        let rms = ms.sqrt();
        if !(rms > 1e-14 * c.norm()) || !(rms > 0.0) || !rms.is_finite() {
            return Err(Error::DegenerateHomography);
        }
        // The covariance in units of the RMS radius (its eigenvalues sum to 1).
        let inv = 1.0 / rms;
        let (a, b, d) = (a / ms, b / ms, d / ms);
        let disc = ((a - d) * (a - d) + 4.0 * b * b).sqrt();
        let l1 = 0.5 * (a + d + disc);
        let l2 = (a * d - b * b) / l1;
        if !(l2 > 0.0) || !l2.is_finite() {
            return Err(Error::CollinearPoints);
        }
        // Eigenvector of l1 from whichever row of (C − l1·I) is better conditioned.
        let (ex, ey) = if (a - l1).abs() >= (d - l1).abs() {
            (b, l1 - a)
        } else {
            (l1 - d, b)
        };
        let en = (ex * ex + ey * ey).sqrt();
        let axis = if en > 0.0 {
            Vector2::new(ex / en, ey / en)
        } else {
            Vector2::new(1.0, 0.0)
        };
        Ok(Whitening {
            centroid: c,
            axis,
            scale: Vector2::new(inv / l1.sqrt(), inv / l2.sqrt()),
        })
    }

    /// The whitened point `W·(p − centroid)` (unit covariance).
    #[inline]
    pub fn apply(&self, p: &Vector2<f64>) -> Vector2<f64> {
        let d = p - self.centroid;
        let (c, s) = (self.axis.x, self.axis.y);
        Vector2::new(
            self.scale.x * (c * d.x + s * d.y),
            self.scale.y * (c * d.y - s * d.x),
        )
    }

    /// The centroid and the quadratic form `(α, β, γ)` of the squared whitened radius:
    /// `‖W·(p − centroid)‖² = α·dx² + 2β·dx·dy + γ·dy²` with `d = p − centroid` (the inverse
    /// covariance, from the same factors as [`Whitening::apply`]).
    pub fn radius_form(&self) -> (Vector2<f64>, [f64; 3]) {
        let (c, s) = (self.axis.x, self.axis.y);
        let (k1, k2) = (self.scale.x * self.scale.x, self.scale.y * self.scale.y);
        (
            self.centroid,
            [
                k1 * c * c + k2 * s * s,
                (k1 - k2) * c * s,
                k1 * s * s + k2 * c * c,
            ],
        )
    }

    /// The matrix of [`Whitening::apply`].
    pub fn matrix(&self) -> Matrix3<f64> {
        let (c, s) = (self.axis.x, self.axis.y);
        let (k1, k2) = (self.scale.x, self.scale.y);
        let m = nalgebra::Matrix2::new(k1 * c, k1 * s, -k2 * s, k2 * c);
        let t = -(m * self.centroid);
        Matrix3::new(
            m[(0, 0)],
            m[(0, 1)],
            t.x,
            m[(1, 0)],
            m[(1, 1)],
            t.y,
            0.0,
            0.0,
            1.0,
        )
    }

    /// The inverse of [`Whitening::matrix`].
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        let (c, s) = (self.axis.x, self.axis.y);
        let (i1, i2) = (1.0 / self.scale.x, 1.0 / self.scale.y);
        let o = self.centroid;
        Matrix3::new(c * i1, -s * i2, o.x, s * i1, c * i2, o.y, 0.0, 0.0, 1.0)
    }
}
