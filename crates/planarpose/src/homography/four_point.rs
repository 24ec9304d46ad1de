//! The exact homography through four correspondences, in closed form (no linear solve):
//! compose the projective maps unit square → model quad and unit square → image quad
//! (Heckbert, "Fundamentals of Texture Mapping and Image Warping", 1989, §2.2.3).
//!
//! Contract: 4 points `u[i] → q[i]`, no three collinear in either set → `H`, `H[2,2] = 1`.

use super::normalization::Whitening;
use super::with_unit_h33;
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector2};

/// The projective map taking (0,0), (1,0), (1,1), (0,1) to `p[0]`, `p[1]`, `p[2]`, `p[3]`.
pub fn unit_square_to_quad(p: &[Vector2<f64>; 4]) -> Result<Matrix3<f64>> {
    let d1 = p[1] - p[2];
    let d2 = p[3] - p[2];
    let d3 = p[0] - p[1] + p[2] - p[3];
    let den = d1.x * d2.y - d2.x * d1.y;
    // Relative test: |den| is an area, compare it with the squared extent of the quad.
    let extent = (p[0] - p[2])
        .norm_squared()
        .max((p[1] - p[3]).norm_squared());
    if !(den.abs() > 1e-14 * extent) || !den.is_finite() {
        return Err(Error::DegenerateHomography);
    }
    let g = (d3.x * d2.y - d2.x * d3.y) / den;
    let h = (d1.x * d3.y - d3.x * d1.y) / den;
    Ok(Matrix3::new(
        p[1].x - p[0].x + g * p[1].x,
        p[3].x - p[0].x + h * p[3].x,
        p[0].x,
        p[1].y - p[0].y + g * p[1].y,
        p[3].y - p[0].y + h * p[3].y,
        p[0].y,
        g,
        h,
        1.0,
    ))
}

/// The homography with `H·[u[i], 1] ∝ [q[i], 1]` for the four given points.
///
/// Both quadrilaterals are whitened first ([`Whitening`]): the closed form divides by areas,
/// which for a thin quadrilateral are small differences of large products (a 1:1000 quad lost
/// ~1e-7 of the pose to rounding); after whitening each quad is as well shaped as a square and
/// the composition with the two affine maps is exact to rounding.
pub fn homography(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> Result<Matrix3<f64>> {
    let wu = Whitening::of(u).map_err(|_| Error::CollinearPoints)?;
    let wq = Whitening::of(q).map_err(|_| Error::DegenerateHomography)?;
    let a = u.map(|p| wu.apply(&p));
    let b = q.map(|p| wq.apply(&p));
    let to_model = unit_square_to_quad(&a).map_err(|_| Error::CollinearPoints)?;
    let to_image = unit_square_to_quad(&b)?;
    let inv = to_model.try_inverse().ok_or(Error::CollinearPoints)?;
    with_unit_h33(wq.inverse_matrix() * (to_image * inv) * wu.matrix())
}
