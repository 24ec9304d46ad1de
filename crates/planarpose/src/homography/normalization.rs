//! Hartley's isotropic normalisation: translate to the centroid, scale to RMS radius √2.

use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector2};

/// `p' = scale·(p − centroid)`.
#[derive(Debug, Clone, Copy)]
pub struct Normalization {
    pub centroid: Vector2<f64>,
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
