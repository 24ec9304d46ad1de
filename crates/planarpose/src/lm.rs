//! Damped Gauss–Newton (Levenberg–Marquardt, Marquardt's diagonal scaling) for the small
//! fixed-size least-squares problems of the crate: homography refinement and pose refinement.
//!
//! Contract: from a start where the cost is defined, returns parameters whose cost is never
//! higher than the start's (a step is taken only when it strictly lowers the cost), with an
//! honest convergence flag. No heap allocation: the normal equations are `P × P` fixed-size.
//! (Levenberg 1944, Marquardt 1963; the step-acceptance rule of Nocedal & Wright, Numerical
//! Optimization, §10.3.)

use nalgebra::{SMatrix, SVector};

/// A sum-of-squares cost in `P` local parameters.
pub(crate) trait LeastSquares<const P: usize> {
    /// The point the local parameters are taken about (a homography, a pose).
    type Params: Copy;

    /// `Σ rᵢ²`, or `None` where it is undefined (a point mapped to infinity, a non-finite value).
    fn cost(&self, x: &Self::Params) -> Option<f64>;

    /// The cost with the normal equations `JᵀJ` and `Jᵀr` of the local parametrisation at `x`.
    fn normal_equations(
        &self,
        x: &Self::Params,
    ) -> Option<(f64, SMatrix<f64, P, P>, SVector<f64, P>)>;

    /// `x` moved by the local step `delta`.
    fn retract(&self, x: &Self::Params, delta: &SVector<f64, P>) -> Self::Params;
}

/// What [`minimize`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Outcome<T> {
    pub params: T,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// Accepted steps.
    pub iterations: usize,
    /// The predicted decrease of a further step fell below rounding of the cost (or the cost
    /// is zero): a local minimum to working precision.
    pub converged: bool,
}

/// Relative predicted decrease below which a step cannot be resolved in the cost's rounding.
const PREDICTED_DECREASE_TOL: f64 = 1e-14;

/// Minimises the cost from `start`: undamped Gauss–Newton steps while they lower the cost,
/// Marquardt damping `JᵀJ + λ·diag(JᵀJ)` (λ raised ×10 per rejected step, lowered ×10 per
/// accepted one, back to 0 below 1e-9) otherwise. `None` when the cost is undefined at `start`.
pub(crate) fn minimize<const P: usize, L: LeastSquares<P>>(
    problem: &L,
    start: L::Params,
    max_iterations: usize,
) -> Option<Outcome<L::Params>> {
    let (mut cost, mut jtj, mut jtr) = problem.normal_equations(&start)?;
    if !cost.is_finite() {
        return None;
    }
    let mut out = Outcome {
        params: start,
        initial_cost: cost,
        final_cost: cost,
        iterations: 0,
        converged: false,
    };
    let mut lambda = 0.0f64;
    // Rejected steps only cost a cost evaluation; bound them separately.
    let mut rejections = 0usize;
    while out.iterations < max_iterations && rejections < 60 {
        let max_diag = (0..P).map(|i| jtj[(i, i)]).fold(0.0f64, f64::max);
        if cost <= 0.0 || !(max_diag > 0.0) || !max_diag.is_finite() {
            // An exact fit, or a zero Jacobian: no direction lowers the cost to first order.
            out.converged = cost <= 0.0 || jtr.iter().all(|g| *g == 0.0);
            break;
        }
        let mut a = jtj;
        for i in 0..P {
            a[(i, i)] += lambda * jtj[(i, i)].max(1e-12 * max_diag);
        }
        let delta = match a.cholesky() {
            Some(ch) => -ch.solve(&jtr),
            None => {
                lambda = raise(lambda);
                rejections += 1;
                continue;
            }
        };
        // Decrease of Σr² predicted by the linearised residuals.
        let predicted = -(2.0 * delta.dot(&jtr) + (jtj * delta).dot(&delta));
        if !predicted.is_finite() || delta.iter().any(|d| !d.is_finite()) {
            lambda = raise(lambda);
            rejections += 1;
            continue;
        }
        if predicted <= PREDICTED_DECREASE_TOL * cost {
            out.converged = true;
            break;
        }
        let candidate = problem.retract(&out.params, &delta);
        let accepted = match problem.cost(&candidate) {
            Some(c) if c < cost => problem.normal_equations(&candidate),
            _ => None,
        };
        match accepted {
            Some((c, jtj2, jtr2)) if c < cost => {
                let decrease = cost - c;
                out.params = candidate;
                out.iterations += 1;
                cost = c;
                jtj = jtj2;
                jtr = jtr2;
                lambda = if lambda < 1e-9 { 0.0 } else { lambda / 10.0 };
                if decrease <= PREDICTED_DECREASE_TOL * cost {
                    out.converged = true;
                    break;
                }
            }
            _ => {
                lambda = raise(lambda);
                rejections += 1;
            }
        }
    }
    out.final_cost = cost;
    Some(out)
}

#[inline]
fn raise(lambda: f64) -> f64 {
    if lambda == 0.0 {
        1e-4
    } else {
        lambda * 10.0
    }
}
