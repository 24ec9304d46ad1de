//! Homography estimators: model plane (canonical 2D points) → normalised image coordinates.
//!
//! Every estimator takes the canonical model points `u` (centred, z = 0 dropped) and the
//! undistorted normalised image points `q`, and returns `H` with `H[2,2] = 1`.
//! One estimator per file; [`estimate`] dispatches on [`HomographyMethod`].

pub mod dlt;
pub mod four_point;
pub mod harker_oleary;
pub mod ml_gauss_newton;
pub mod normalization;
pub mod square;
pub mod symmetric_transfer;
pub mod taubin;

use crate::error::{Error, Result};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2};

/// The homography estimators available to IPPE and to homography decomposition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum HomographyMethod {
    /// Harker & O'Leary (BMVC 2005): total least squares with equilibration. The paper's choice.
    #[default]
    HarkerOLeary,
    /// Hartley's normalised Direct Linear Transform.
    Dlt,
    /// The exact homography through four points (requires n = 4).
    FourPoint,
    /// Taubin's gradient-weighted algebraic fit (TAUB).
    Taubin,
    /// Maximum likelihood for image noise by Gauss–Newton (MLGN).
    MlGaussNewton,
    /// Symmetric transfer error by Gauss–Newton (STGN), for noisy models.
    SymmetricTransfer,
}

impl HomographyMethod {
    /// Short name used by the Python API and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            HomographyMethod::HarkerOLeary => "ho",
            HomographyMethod::Dlt => "dlt",
            HomographyMethod::FourPoint => "four_point",
            HomographyMethod::Taubin => "taubin",
            HomographyMethod::MlGaussNewton => "mlgn",
            HomographyMethod::SymmetricTransfer => "stgn",
        }
    }

    /// Parses a short name (`"ho"`, `"dlt"`, `"four_point"`, `"taubin"`, `"mlgn"`, `"stgn"`).
    pub fn from_name(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "ho" | "harker_oleary" => Ok(HomographyMethod::HarkerOLeary),
            "dlt" => Ok(HomographyMethod::Dlt),
            "four_point" | "4pt" => Ok(HomographyMethod::FourPoint),
            "taubin" => Ok(HomographyMethod::Taubin),
            "mlgn" => Ok(HomographyMethod::MlGaussNewton),
            "stgn" => Ok(HomographyMethod::SymmetricTransfer),
            other => Err(Error::InvalidOption(format!(
                "unknown homography method {other:?}; expected one of \"ho\", \"dlt\", \"four_point\", \
                 \"taubin\", \"mlgn\", \"stgn\""
            ))),
        }
    }
}

/// Estimates the homography mapping `u[i]` to `q[i]` (`H[2,2] = 1`).
pub fn estimate(
    method: HomographyMethod,
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
) -> Result<Matrix3<f64>> {
    // With exactly four points every linear estimator's answer is the homography through them
    // (the algebraic costs, Taubin's quotient included, are zero there); the
    // closed form computes it without squaring the conditioning of a near-collinear triple
    // (the normal equations lose up to all digits there).
    if u.len() == 4
        && q.len() == 4
        && matches!(
            method,
            HomographyMethod::HarkerOLeary | HomographyMethod::Dlt | HomographyMethod::Taubin
        )
    {
        return four_point::homography(&[u[0], u[1], u[2], u[3]], &[q[0], q[1], q[2], q[3]]);
    }
    match method {
        HomographyMethod::HarkerOLeary => harker_oleary::homography(u, q),
        HomographyMethod::Dlt => dlt::homography(u, q),
        HomographyMethod::FourPoint => {
            if u.len() != 4 || q.len() != 4 {
                return Err(Error::InvalidOption(format!(
                    "the four_point homography needs exactly 4 points, got {}",
                    u.len()
                )));
            }
            four_point::homography(&[u[0], u[1], u[2], u[3]], &[q[0], q[1], q[2], q[3]])
        }
        HomographyMethod::Taubin => taubin::homography(u, q),
        HomographyMethod::MlGaussNewton => ml_gauss_newton::homography(u, q),
        HomographyMethod::SymmetricTransfer => symmetric_transfer::homography(u, q),
    }
}

/// Rescales so that `H[2,2] = 1`, rejecting homographies that send the model centroid to
/// infinity or contain non-finite values.
pub(crate) fn with_unit_h33(mut h: Matrix3<f64>) -> Result<Matrix3<f64>> {
    // The centroid's image is the third column: compare H[2,2] with it alone, since the first two
    // columns scale with 1/(model unit) and would make the test depend on the unit.
    let scale = h[(0, 2)].abs().max(h[(1, 2)].abs()).max(h[(2, 2)].abs());
    let h22 = h[(2, 2)];
    if !(h22.abs() > 1e-14 * scale) {
        return Err(Error::DegenerateHomography);
    }
    h *= 1.0 / h22;
    // x·(1/x) can miss 1 by an ulp: the contract is H[2,2] = 1 exactly.
    h[(2, 2)] = 1.0;
    // One finiteness check after scaling catches non-finite input and overflow alike.
    if h.iter().all(|x| x.is_finite()) {
        Ok(h)
    } else {
        Err(Error::DegenerateHomography)
    }
}

/// With exactly four correspondences every least-squares estimator (DLT, Harker–O'Leary) returns
/// the one homography through them, which the closed form computes faster and more accurately
/// (the eigen-based estimators square the conditioning of thin quadrilaterals). `None` when the
/// closed form does not apply (n ≠ 4, or three of the points collinear): the caller then runs
/// its own algorithm.
#[inline]
pub(crate) fn four_point_shortcut(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if u.len() != 4 || q.len() != 4 {
        return None;
    }
    four_point::homography(&[u[0], u[1], u[2], u[3]], &[q[0], q[1], q[2], q[3]]).ok()
}

/// One Newton step towards the null vector of `DᵀD` with the residual computed from the rows of
/// `D` themselves: `grad = Σ dᵢ(dᵢ·h)` (accumulated by the caller in a pass over the data),
/// `h ← normalise(h − P·(DᵀD + tr·hhᵀ)⁻¹·grad)` with `P` the projection off `h`.
///
/// The eigenvector of the accumulated `DᵀD` is only accurate to `ε·κ(D)²` (the normal matrix
/// squares the conditioning); the explicit residual brings it to `ε·κ(D)`, which is what makes
/// near-fronto-parallel poses (where the tilt is a square root of J's error) exact. On noisy
/// data the step leaves the smallest eigenvector where it is. One function per dimension
/// (3 for Harker–O'Leary, 9 for the DLT), fixed-size and allocation-free.
macro_rules! refine_null_vector_impl {
    ($name:ident, $d:literal) => {
        pub(crate) fn $name(
            dtd: &SMatrix<f64, $d, $d>,
            h: &SVector<f64, $d>,
            grad: &SVector<f64, $d>,
        ) -> SVector<f64, $d> {
            let m = dtd + h * h.transpose() * dtd.trace();
            let Some(mut d) = m.lu().solve(grad) else {
                return *h;
            };
            d -= h * h.dot(&d);
            let w = h - d;
            let norm = w.norm();
            if norm.is_finite() && norm > 0.0 {
                w / norm
            } else {
                *h
            }
        }
    };
}
refine_null_vector_impl!(refine_null_vector3, 3);
refine_null_vector_impl!(refine_null_vector9, 9);

/// Unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite `D × D`
/// matrix, polished by inverse iteration (the matrix is singular for noise-free data, so the
/// polish is exact there).
///
/// The eigen solver's columns are not trusted to match its eigenvalues: on matrices whose
/// eigenvalues span ~19 orders of magnitude (the systems of thin targets) nalgebra returned the
/// eigenvector of the second-smallest eigenvalue under the label of the smallest, and
/// Harker–O'Leary gave a 64° wrong pose from it. The column of smallest Rayleigh residual
/// `‖S·v‖` is taken instead, which is what the smallest eigenvector is.
/// One function per dimension (3: Harker–O'Leary, 7: Taubin, 9: DLT), fixed-size.
macro_rules! smallest_eigenvector_impl {
    ($name:ident, $d:literal) => {
        pub(crate) fn $name(s: &SMatrix<f64, $d, $d>) -> SVector<f64, $d> {
            let scale = s.abs().max().max(f64::MIN_POSITIVE);
            let m = s / scale;
            let eig = nalgebra::SymmetricEigen::new(m);
            let residual = |v: &SVector<f64, $d>| (m * v).norm_squared() / v.norm_squared();
            let mut v: SVector<f64, $d> = eig.eigenvectors.column(0).into_owned();
            let mut best = residual(&v);
            for k in 1..$d {
                let c: SVector<f64, $d> = eig.eigenvectors.column(k).into_owned();
                let r = residual(&c);
                if r < best {
                    best = r;
                    v = c;
                }
            }
            // Inverse iteration with a shift just below the eigenvalue: each step contracts the other
            // eigen-directions by (λ_min − shift)/(λ_k − shift); two steps take a few ulps to rounding.
            let lambda = v.dot(&(m * v));
            let shifted = m - SMatrix::<f64, $d, $d>::identity() * (lambda - 1e-12);
            let lu = shifted.lu();
            for _ in 0..2 {
                match lu.solve(&v) {
                    Some(w) if w.norm().is_finite() && w.norm() > 0.0 => {
                        let w = w / w.norm();
                        if residual(&w) > best {
                            break;
                        }
                        best = residual(&w);
                        v = w;
                    }
                    _ => break,
                }
            }
            v
        }
    };
}
smallest_eigenvector_impl!(smallest_eigenvector3, 3);
smallest_eigenvector_impl!(smallest_eigenvector7, 7);
smallest_eigenvector_impl!(smallest_eigenvector9, 9);

/// Checks the shared preconditions of the n ≥ 4 estimators.
#[inline]
pub(crate) fn check_inputs(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<()> {
    crate::validate::check_counts(u.len(), q.len(), 4)
}
