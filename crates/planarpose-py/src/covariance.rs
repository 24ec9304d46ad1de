//! The `covariance=` and `sigma_px=` options shared by every solve, and the one policy for the
//! covariance a candidate carries.
//!
//! Policy: a candidate's covariance is centred on the candidate's own pose — σ²(JᵀJ)⁻¹ of the
//! pixel residuals through the full camera model at that pose, plus the other branch of the
//! two-fold ambiguity where the data cannot exclude it (`covariance::solution_covariances` with
//! `refine: false`). With `refine=True` the candidates are the maximum-likelihood poses and the
//! 95 % ellipsoid is calibrated (README's coverage table); without refinement the IPPE pose is
//! not the ML one and the same matrix under-covers (also in the table). σ is `sigma_px` when
//! given, else estimated from the residuals with 2N − 6 degrees of freedom, which needs
//! 2N − 6 ≥ 8: a square marker (N = 4) must give `sigma_px`.

use crate::convert::{err, flag, real, Opt};
use nalgebra::Matrix6;
use planarpose::covariance::{solution_covariances, CovarianceOptions, DEFAULT_MIN_DOF};
use planarpose::reprojection::Observations;
use planarpose::{Error, ModelPoints, Result, Solution};
use pyo3::prelude::*;

/// The options of a solve's `covariance=` / `sigma_px=` pair; `None` when no covariance is
/// wanted (then nothing is computed). `sigma_px` without `covariance=True` is refused, so a
/// forgotten flag does not silently give no covariance.
pub fn request(covariance: &Opt<'_>, sigma_px: &Opt<'_>) -> PyResult<Option<CovarianceOptions>> {
    let wanted = covariance.or(false, |o| flag(o, "covariance"))?;
    let sigma = match sigma_px {
        Opt::Given(o) if !o.is_none() => {
            let s = real(o, "sigma_px")?;
            if !(s > 0.0 && s.is_finite()) {
                return Err(crate::convert::bad(format!(
                    "sigma_px must be a finite number > 0 (pixels), got {s}"
                )));
            }
            Some(s)
        }
        _ => None,
    };
    if !wanted {
        if sigma.is_some() {
            return Err(crate::convert::bad(
                "sigma_px is used only with covariance=True",
            ));
        }
        return Ok(None);
    }
    let mut opts = CovarianceOptions::default();
    opts.sigma_px = sigma;
    // Centred on the candidate as returned (already the ML pose when refined).
    opts.refine = false;
    Ok(Some(opts))
}

/// Refuses, before any solve, a σ that would have to be estimated from too few residuals
/// (2N − 6 < 8; a square marker has 2).
pub fn check_dof(opts: &CovarianceOptions, n: usize) -> PyResult<()> {
    let dof = (2 * n).saturating_sub(6);
    if opts.sigma_px.is_none() && dof < DEFAULT_MIN_DOF {
        return Err(err(Error::SigmaRequired { dof }));
    }
    Ok(())
}

/// Both candidates' covariances over (rvec, t), by the policy above.
pub fn pair(
    solution: &Solution,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &CovarianceOptions,
) -> Result<[Matrix6<f64>; 2]> {
    let c = solution_covariances(&solution.candidates, model, obs, opts)?;
    Ok([c[0].covariance, c[1].covariance])
}
