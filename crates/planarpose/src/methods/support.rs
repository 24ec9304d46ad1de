//! Small helpers shared by the PnP baselines: the input check on a [`Problem`], centroids,
//! bearings, lifting plane points to z = 0, finiteness of a matrix. (Absolute orientation lives
//! in [`super::alignment`], polynomials in `crate::poly`.)
//!
//! Contract: every function here is total and never panics.

use super::Problem;
use crate::error::Result;
use nalgebra::{Matrix3, Vector2, Vector3};

/// [`crate::validate::check_problem`] on a [`Problem`].
#[inline]
pub(crate) fn check_problem(p: &Problem<'_>, needed: usize) -> Result<()> {
    crate::validate::check_problem(p.u, p.q, needed)
}

pub(crate) fn mean2(p: &[Vector2<f64>]) -> Vector2<f64> {
    let mut c = Vector2::zeros();
    for x in p {
        c += x;
    }
    c / p.len().max(1) as f64
}

/// `[q, 1]` normalised to a unit bearing.
#[inline]
pub(crate) fn bearing(q: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(q.x, q.y, 1.0).normalize()
}

#[inline]
pub(crate) fn lift(u: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(u.x, u.y, 0.0)
}

/// Whether every entry is finite.
#[inline]
pub(crate) fn finite3(m: &Matrix3<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}
