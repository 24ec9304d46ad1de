//! Rotation helpers and the square marker's model points, bound from the core (`pose.rs`,
//! `solve.rs`) so Python never re-derives them: `rodrigues`, `rotation_to_rvec`,
//! `rotation_angle`, `square_object_points`.

use crate::convert::maybe_detach;
use crate::convert::{bad, err, mat3_out, real, row_major, shape_str, vec3_out, with_f64};
use nalgebra::{Matrix3, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::IntoPyArray;
use planarpose::pose::{rotation_angle as angle_of, rotation_to_rvec as rvec_of, rvec_to_rotation};
use planarpose::Error;
use pyo3::prelude::*;
use pyo3::types::PyFloat;

/// Largest accepted ‖RᵀR − I‖ (Frobenius) of a rotation given by the user: loose enough for
/// rotations stored in float32 (rounding ~1e-7), tight enough to refuse a matrix that is not one.
const ORTHONORMALITY_TOLERANCE: f64 = 1e-6;

/// Batches this long are converted without the GIL.
const LONG_BATCH: usize = 64;

/// Checks that `r` is a proper rotation; `index` names the item of a batch.
fn check_rotation(r: &Matrix3<f64>, name: &str, index: Option<usize>) -> PyResult<()> {
    let at = index.map_or(String::new(), |i| format!("[{i}]"));
    if !r.iter().all(|x| x.is_finite()) {
        return Err(bad(format!(
            "{name}{at} contains a non-finite value (NaN or inf)"
        )));
    }
    let off = (r.transpose() * r - Matrix3::identity()).norm();
    let det = r.determinant();
    // Both are finite here (the entries are).
    if off > ORTHONORMALITY_TOLERANCE || det <= 0.0 {
        return Err(bad(format!(
            "{name}{at} is not a rotation matrix: |R^T R - I| = {off:.2e} (tolerance {ORTHONORMALITY_TOLERANCE:.0e}), det = {det:.6}"
        )));
    }
    Ok(())
}

fn check_rvec(v: &Vector3<f64>, name: &str, index: Option<usize>) -> PyResult<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        let at = index.map_or(String::new(), |i| format!("[{i}]"));
        Err(bad(format!(
            "{name}{at} contains a non-finite value (NaN or inf)"
        )))
    }
}

/// A rotation given as a (3, 3) matrix (checked to be a rotation) or a Rodrigues vector
/// ((3,), (3, 1) or (1, 3), radians).
pub fn rotation_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    with_f64(obj, name, |shape, v| match shape {
        [3, 3] => {
            let r = Matrix3::from_row_slice(v);
            check_rotation(&r, name, None)?;
            Ok(r)
        }
        [3] | [3, 1] | [1, 3] => {
            let w = Vector3::new(v[0], v[1], v[2]);
            check_rvec(&w, name, None)?;
            Ok(rvec_to_rotation(&w))
        }
        _ => Err(bad(format!(
            "{name} must be a (3, 3) rotation matrix or a (3,) Rodrigues vector, got shape {}",
            shape_str(shape)
        ))),
    })
}

/// Rotation matrices stacked (M, 3, 3), or one (3, 3) (`None` for M).
fn rotations(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Option<usize>, Vec<Matrix3<f64>>)> {
    with_f64(obj, name, |shape, v| {
        let (m, single) = match shape {
            [3, 3] => (1, true),
            [m, 3, 3] => (*m, false),
            _ => {
                return Err(bad(format!(
                    "{name} must have shape (3, 3) or (M, 3, 3), got {}",
                    shape_str(shape)
                )))
            }
        };
        let rs: Vec<Matrix3<f64>> = v
            .as_chunks::<9>()
            .0
            .iter()
            .map(|c| Matrix3::from_row_slice(c))
            .collect();
        for (i, r) in rs.iter().enumerate() {
            check_rotation(r, name, (!single).then_some(i))?;
        }
        Ok(((!single).then_some(m), rs))
    })
}

/// Rodrigues' formula: the rotation matrix of a rotation vector (axis × angle, radians).
///
/// ``rvec`` (3,) or (3, 1) → (3, 3); (M, 3) or OpenCV's (M, 1, 3) → (M, 3, 3).
#[pyfunction]
pub fn rodrigues<'py>(py: Python<'py>, rvec: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (single, vs) = with_f64(rvec, "rvec", |shape, v| {
        let single = match shape {
            [3] | [3, 1] => true,
            [_, 3] | [_, 1, 3] => false,
            _ => {
                return Err(bad(format!(
                    "rvec must have shape (3,) or (M, 3), got {}",
                    shape_str(shape)
                )))
            }
        };
        let vs: Vec<Vector3<f64>> = v
            .as_chunks::<3>()
            .0
            .iter()
            .map(|c| Vector3::new(c[0], c[1], c[2]))
            .collect();
        Ok((single, vs))
    })?;
    for (i, w) in vs.iter().enumerate() {
        check_rvec(w, "rvec", (!single).then_some(i))?;
    }
    if single {
        return Ok(mat3_out(py, &rvec_to_rotation(&vs[0])).into_any());
    }
    let m = vs.len();
    let out = maybe_detach(py, m >= LONG_BATCH, || {
        vs.iter()
            .flat_map(|w| row_major(&rvec_to_rotation(w)))
            .collect::<Vec<f64>>()
    });
    let a = Array3::from_shape_vec((m, 3, 3), out).map_err(|e| bad(format!("internal: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The rotation vector (axis × angle, angle in [0, π] radians, correct at 180°) of a rotation
/// matrix: (3, 3) → (3,); (M, 3, 3) → (M, 3). Matrices that are not rotations are refused.
#[pyfunction]
#[allow(non_snake_case)]
pub fn rotation_to_rvec<'py>(
    py: Python<'py>,
    R: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (m, rs) = rotations(R, "R")?;
    match m {
        None => Ok(vec3_out(py, &rvec_of(&rs[0])).into_any()),
        Some(m) => {
            let out = maybe_detach(py, m >= LONG_BATCH, || {
                rs.iter()
                    .flat_map(|r| {
                        let w = rvec_of(r);
                        [w.x, w.y, w.z]
                    })
                    .collect::<Vec<f64>>()
            });
            let a =
                Array2::from_shape_vec((m, 3), out).map_err(|e| bad(format!("internal: {e}")))?;
            Ok(a.into_pyarray(py).into_any())
        }
    }
}

/// Angle in radians, in [0, π], of the rotation taking ``Ra`` to ``Rb`` (of ``Raᵀ·Rb``),
/// accurate near 0 and near π. (3, 3) and (3, 3) → float; (M, 3, 3) against (M, 3, 3) or
/// against one (3, 3) → (M,).
#[pyfunction]
#[allow(non_snake_case)]
pub fn rotation_angle<'py>(
    py: Python<'py>,
    Ra: &Bound<'py, PyAny>,
    Rb: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (ma, a) = rotations(Ra, "Ra")?;
    let (mb, b) = rotations(Rb, "Rb")?;
    let m = match (ma, mb) {
        (None, None) => {
            return Ok(PyFloat::new(py, angle_of(&(a[0].transpose() * b[0]))).into_any());
        }
        (Some(m), None) | (None, Some(m)) => m,
        (Some(x), Some(y)) if x == y => x,
        (Some(x), Some(y)) => {
            return Err(bad(format!(
                "Ra and Rb must hold the same number of rotations (or one of them one), got {x} and {y}"
            )))
        }
    };
    let pick = |v: &[Matrix3<f64>], i: usize| if v.len() == 1 { v[0] } else { v[i] };
    let out = maybe_detach(py, m >= LONG_BATCH, || {
        (0..m)
            .map(|i| angle_of(&(pick(&a, i).transpose() * pick(&b, i))))
            .collect::<Vec<f64>>()
    });
    Ok(Array1::from(out).into_pyarray(py).into_any())
}

/// (4, 3) model corners of a square marker of side ``side_length`` in OpenCV's
/// SOLVEPNP_IPPE_SQUARE (and ArUco) order: (−s/2, s/2, 0), (s/2, s/2, 0), (s/2, −s/2, 0),
/// (−s/2, −s/2, 0).
#[pyfunction]
pub fn square_object_points<'py>(
    py: Python<'py>,
    side_length: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = real(side_length, "side_length")?;
    if !(s.is_finite() && s > 0.0) {
        return Err(err(Error::InvalidSideLength(s)));
    }
    let c = planarpose::square_object_points(s);
    Ok(numpy::ndarray::arr2(&c).into_pyarray(py).into_any())
}
