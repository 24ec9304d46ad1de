//! The analytic homography of a square marker (the AR case of the paper's §5.3).
//!
//! Contract: 4 normalised image corners in OpenCV's SOLVEPNP_IPPE_SQUARE order, the model
//! corners being (−s/2, s/2), (s/2, s/2), (s/2, −s/2), (−s/2, −s/2) → `H`, `H[2,2] = 1`.
//! About 60 floating-point operations, no allocation.

use super::four_point::unit_square_to_quad;
use super::with_unit_h33;
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector2};

/// The model corners of a square marker of side `side` (any unit; the corners are in that
/// unit) in OpenCV's SOLVEPNP_IPPE_SQUARE order: (−s/2, s/2, 0), (s/2, s/2, 0), (s/2, −s/2, 0),
/// (−s/2, −s/2, 0). The one definition of the square's corners.
pub fn square_object_points(side: f64) -> [[f64; 3]; 4] {
    let h = 0.5 * side;
    [[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]]
}

/// [`square_object_points`] on the plane z = 0, as 2D points (the square's canonical frame is
/// its own frame: centred, on z = 0).
pub fn square_corners(side: f64) -> [Vector2<f64>; 4] {
    square_object_points(side).map(|p| Vector2::new(p[0], p[1]))
}

/// The homography from the square's plane to the image corners `q`.
pub fn homography(q: &[Vector2<f64>; 4], side: f64) -> Result<Matrix3<f64>> {
    // A subnormal side (1e-320) has no finite reciprocal: refuse it as a side, not as a
    // degenerate image.
    if !(side > 0.0 && side.is_finite() && (1.0 / side).is_finite()) {
        return Err(Error::InvalidSideLength(side));
    }
    // The model corners are the unit square under X = s·u − s/2, Y = s/2 − s·v, whose inverse
    // is u = X/s + 1/2, v = 1/2 − Y/s: compose it on the right analytically.
    let m = unit_square_to_quad(q)?;
    let inv_s = 1.0 / side;
    let to_unit = Matrix3::new(inv_s, 0.0, 0.5, 0.0, -inv_s, 0.5, 0.0, 0.0, 1.0);
    with_unit_h33(m * to_unit)
}
