//! Python bindings of planarpose (PyO3 + numpy): conversion, validation and GIL release only.
//!
//! The functions and classes registered here *are* the public Python API (re-exported by
//! `python/planarpose/_api.py`; typed in `_planarpose.pyi`). By area: `convert` (array and option
//! conversion shared by all), `types` (Candidate, Solution, BatchSolution), `camera` (Camera), `solve`,
//! `batch`, `methods`, `geometry`, `robust` (solve_ransac), `covariance` (the `covariance=`
//! option's policy), `smoothing` (PoseFilter). Every input is validated and copied before the core runs, so
//! no input can panic across the FFI or change under a solve.

mod batch;
mod camera;
mod convert;
mod covariance;
mod geometry;
mod methods;
mod robust;
mod smoothing;
mod solve;
mod types;

use pyo3::prelude::*;

#[pymodule]
fn _planarpose(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add(
        "PlanarPoseError",
        m.py().get_type::<convert::PlanarPoseError>(),
    )?;
    m.add_class::<types::PyCandidate>()?;
    m.add_class::<types::PySolution>()?;
    m.add_class::<types::PyBatchSolution>()?;
    m.add(
        "NoConsensusError",
        m.py().get_type::<convert::NoConsensusError>(),
    )?;
    m.add_class::<camera::PyCamera>()?;
    m.add_class::<robust::PyRobustSolution>()?;
    m.add_class::<smoothing::PyPoseFilter>()?;
    m.add_class::<smoothing::PyFilterOutput>()?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve::solve_normalized, m)?)?;
    m.add_function(wrap_pyfunction!(solve::solve_square, m)?)?;
    m.add_function(wrap_pyfunction!(solve::solve_square_normalized, m)?)?;
    m.add_function(wrap_pyfunction!(solve::refine_pose, m)?)?;
    m.add_function(wrap_pyfunction!(batch::solve_batch, m)?)?;
    m.add_function(wrap_pyfunction!(batch::solve_square_batch, m)?)?;
    m.add_function(wrap_pyfunction!(robust::solve_ransac, m)?)?;
    m.add_function(wrap_pyfunction!(methods::estimate, m)?)?;
    m.add_function(wrap_pyfunction!(methods::affine_fit, m)?)?;
    m.add_function(wrap_pyfunction!(methods::homography_transfer_error, m)?)?;
    m.add_function(wrap_pyfunction!(methods::method_list, m)?)?;
    m.add_function(wrap_pyfunction!(methods::homography, m)?)?;
    m.add_function(wrap_pyfunction!(methods::ippe, m)?)?;
    m.add_function(wrap_pyfunction!(methods::p3p, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::rodrigues, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::rotation_to_rvec, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::rotation_angle, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::square_object_points, m)?)?;
    m.add_function(wrap_pyfunction!(convert::as_points, m)?)?;
    Ok(())
}
