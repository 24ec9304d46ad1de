//! Any plane → the canonical frame: model points centred on their centroid and rotated by a
//! proper rotation (never a reflection) onto z = 0.
//!
//! With `X_o = origin + rotation·[u, 0]ᵀ`, a pose `(R', t')` of the canonical points `u` is the
//! pose `(R'·rotationᵀ, t' − R'·rotationᵀ·origin)` of the user's points.

use crate::error::{Error, Result};
use crate::lanes::lane_sum;
use crate::pose::Pose;
use nalgebra::{Matrix3, Vector2, Vector3};

/// Default largest off-plane distance of 3D model points, relative to their RMS in-plane spread,
/// accepted as coplanar: 1e-3 accepts measured boards (float32 coordinates far from the origin,
/// sub-micrometre flatness errors), as OpenCV does; the points are then projected onto the
/// fitted plane and the measured deviation is reported ([`CanonicalFrame::plane_deviation`]).
pub const DEFAULT_PLANE_TOLERANCE: f64 = 1e-3;

/// Below this ratio of the second to the first principal spread, points are collinear.
const COLLINEARITY_TOLERANCE: f64 = 1e-10;

/// The model points, 2D on z = 0 or 3D on any plane, as row-major `(N, 2)` or `(N, 3)` arrays.
#[derive(Debug, Clone, Copy)]
pub enum ModelPoints<'a> {
    /// `(N, 2)` points `(x, y)` on the plane z = 0 of the object frame.
    Planar(&'a [[f64; 2]]),
    /// `(N, 3)` points on any plane (coplanar within `plane_tolerance`).
    Spatial(&'a [[f64; 3]]),
}

impl ModelPoints<'_> {
    /// N, the number of points.
    pub fn len(&self) -> usize {
        match self {
            ModelPoints::Planar(p) => p.len(),
            ModelPoints::Spatial(p) => p.len(),
        }
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` as a 3-vector (z = 0 for planar input).
    #[inline]
    pub fn point(&self, i: usize) -> Vector3<f64> {
        match self {
            ModelPoints::Planar(p) => Vector3::new(p[i][0], p[i][1], 0.0),
            ModelPoints::Spatial(p) => Vector3::new(p[i][0], p[i][1], p[i][2]),
        }
    }
}

/// The transform between the user's object frame and the canonical plane frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanonicalFrame {
    /// Centroid of the model points, in the user's object frame.
    pub origin: Vector3<f64>,
    /// Proper rotation whose third column is the plane normal; the identity for z = const planes.
    pub rotation: Matrix3<f64>,
    /// RMS distance of the model points from their centroid (the scale every tolerance is relative to).
    pub spread: f64,
    /// Largest distance of a 3D model point from the fitted plane, relative to the RMS in-plane
    /// distance from the centroid; 0 for 2D input and points at one z.
    pub plane_deviation: f64,
}

impl CanonicalFrame {
    /// Canonical 2D coordinates of a user-frame point (its off-plane component is dropped).
    #[inline]
    pub fn to_canonical(&self, x: &Vector3<f64>) -> Vector2<f64> {
        let d = x - self.origin;
        let r = &self.rotation;
        Vector2::new(
            r[(0, 0)] * d.x + r[(1, 0)] * d.y + r[(2, 0)] * d.z,
            r[(0, 1)] * d.x + r[(1, 1)] * d.y + r[(2, 1)] * d.z,
        )
    }

    /// Converts a pose of the canonical points into a pose of the user's points.
    pub fn pose_to_user(&self, canonical: &Pose) -> Pose {
        // z = const planes and squares: the frame's rotation is the identity.
        let r = if self.rotation == Matrix3::identity() {
            canonical.r
        } else {
            canonical.r * self.rotation.transpose()
        };
        Pose {
            r,
            t: canonical.t - r * self.origin,
        }
    }

    /// Converts a pose of the user's points into a pose of the canonical points.
    pub fn pose_to_canonical(&self, user: &Pose) -> Pose {
        Pose {
            r: user.r * self.rotation,
            t: user.t + user.r * self.origin,
        }
    }
}

/// A proper rotation whose third column is the unit vector `n`: Eq. 23's `R_v` (the smallest
/// rotation taking the z axis to `n`) for `n_z ≥ 0`, the one home of that formula.
///
/// Written as `I + K + K²/(1 + n_z)` with `K` the cross-product matrix of `e_z × n`, which needs
/// no division by `|n_xy|` and so is exact at `n = e_z`; its third column is `n` itself. For `n_z < 0`, where `1 + n_z` cancels,
/// the same formula at `−n` is followed by the half-turn about x (`diag(1, −1, −1)`), which keeps
/// the rotation proper and its third column `n`.
#[inline]
pub fn rotation_z_to(n: &Vector3<f64>) -> Matrix3<f64> {
    if n.z < 0.0 {
        let r = rotation_z_to(&-n);
        return Matrix3::from_columns(&[r.column(0).into_owned(), -r.column(1), -r.column(2)]);
    }
    let (x, y, z) = (n.x, n.y, n.z);
    let d = 1.0 / (1.0 + z);
    let (xd, yd) = (x * d, y * d);
    Matrix3::new(
        1.0 - x * xd,
        -y * xd,
        x,
        -y * xd,
        1.0 - y * yd,
        y,
        -x,
        -y,
        z,
    )
}

/// The common case in two passes: 2D input, or 3D points all at the same z. Returns `None` for
/// any other plane (handled by the general path) after the first pass. The AVX2 build where
/// the CPU has it (its results bit for bit the portable build's).
fn canonicalize_level(
    model: ModelPoints<'_>,
    out: &mut Vec<Vector2<f64>>,
) -> Result<Option<CanonicalFrame>> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above, cached by std).
        return unsafe { canonicalize_level_avx2(model, out) };
    }
    canonicalize_level_portable(model, out)
}

/// [`canonicalize_level`] compiled for AVX2: the lanes of the first pass become 256-bit
/// instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn canonicalize_level_avx2(
    model: ModelPoints<'_>,
    out: &mut Vec<Vector2<f64>>,
) -> Result<Option<CanonicalFrame>> {
    canonicalize_level_portable(model, out)
}

/// The body of [`canonicalize_level`]: the layout dispatched once, outside the loops.
#[inline(always)]
fn canonicalize_level_portable(
    model: ModelPoints<'_>,
    out: &mut Vec<Vector2<f64>>,
) -> Result<Option<CanonicalFrame>> {
    match model {
        ModelPoints::Planar(p) => level_rows(p, out),
        ModelPoints::Spatial(p) => level_rows(p, out),
    }
}

/// A row of the model points: `(x, y)` on z = 0 or `(x, y, z)`.
trait Row: Copy {
    fn xyz(&self) -> [f64; 3];
}

impl Row for [f64; 2] {
    #[inline(always)]
    fn xyz(&self) -> [f64; 3] {
        [self[0], self[1], 0.0]
    }
}

impl Row for [f64; 3] {
    #[inline(always)]
    fn xyz(&self) -> [f64; 3] {
        *self
    }
}

/// Points per step of [`level_rows`]' first pass: point `i` adds into lane `i % LEVEL_LANES`
/// of every sum, and the lanes are combined as `(l₀ + l₁) + (l₂ + l₃)`.
const LEVEL_LANES: usize = 4;

/// The moments of one lane of [`level_rows`]' first pass, about the first point.
#[derive(Clone, Copy)]
struct LevelMoments {
    sx: [f64; LEVEL_LANES],
    sy: [f64; LEVEL_LANES],
    sxx: [f64; LEVEL_LANES],
    sxy: [f64; LEVEL_LANES],
    syy: [f64; LEVEL_LANES],
    /// Σ(x·0 + y·0) + z·0: zero while every coordinate is finite, NaN after (as
    /// numbers rather than flags, which the optimiser would keep out of the vector registers).
    non_finite: [f64; LEVEL_LANES],
    /// Σ|z − z₀|: zero exactly while every z is the first point's (a difference of distinct
    /// doubles is never zero, and a sum of non-negative terms never returns to zero).
    off_level: [f64; LEVEL_LANES],
}

/// One step of [`level_rows`]' first pass.
// Indexed loops over the lanes, the form the vectoriser keeps in registers.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn level_step<R: Row>(rows: &[R; LEVEL_LANES], p0: &[f64; 3], m: &mut LevelMoments) {
    for l in 0..LEVEL_LANES {
        let [x, y, z] = rows[l].xyz();
        m.non_finite[l] += (x * 0.0 + y * 0.0) + z * 0.0;
        m.off_level[l] += (z - p0[2]).abs();
        let (dx, dy) = (x - p0[0], y - p0[1]);
        m.sx[l] += dx;
        m.sy[l] += dy;
        m.sxx[l] += dx * dx;
        m.sxy[l] += dx * dy;
        m.syy[l] += dy * dy;
    }
}

/// [`canonicalize_level`] of the rows of one layout.
#[inline(always)]
fn level_rows<R: Row>(rows: &[R], out: &mut Vec<Vector2<f64>>) -> Result<Option<CanonicalFrame>> {
    let n = rows.len();
    let Some(first) = rows.first() else {
        return Err(Error::CoincidentPoints);
    };
    // Pass 1: finiteness, whether z is constant, and the moments about the first point (which
    // keeps the centred scatter stable however far the target lies from the origin), in
    // lanes; the last step is padded with the first point, which adds exact zeros.
    let p0 = first.xyz();
    let mut m = LevelMoments {
        sx: [0.0; LEVEL_LANES],
        sy: [0.0; LEVEL_LANES],
        sxx: [0.0; LEVEL_LANES],
        sxy: [0.0; LEVEL_LANES],
        syy: [0.0; LEVEL_LANES],
        non_finite: [0.0; LEVEL_LANES],
        off_level: [0.0; LEVEL_LANES],
    };
    let (steps, rest) = rows.as_chunks::<LEVEL_LANES>();
    for step in steps {
        level_step(step, &p0, &mut m);
    }
    if !rest.is_empty() {
        let mut padded = [*first; LEVEL_LANES];
        padded[..rest.len()].copy_from_slice(rest);
        level_step(&padded, &p0, &mut m);
    }
    if lane_sum(&m.non_finite) != 0.0 {
        let index = rows
            .iter()
            .position(|r| !r.xyz().iter().all(|c| c.is_finite()))
            .unwrap_or(0);
        return Err(Error::NonFinite {
            what: "object_points",
            index,
        });
    }
    if lane_sum(&m.off_level) != 0.0 {
        return Ok(None);
    }
    let (sx, sy) = (lane_sum(&m.sx), lane_sum(&m.sy));
    let (sxx, sxy, syy) = (lane_sum(&m.sxx), lane_sum(&m.sxy), lane_sum(&m.syy));
    let nf = n as f64;
    let origin = Vector3::new(p0[0] + sx / nf, p0[1] + sy / nf, p0[2]);
    let (a, b, c) = (
        (sxx - sx * sx / nf).max(0.0),
        sxy - sx * sy / nf,
        (syy - sy * sy / nf).max(0.0),
    );
    let spread2 = (a + c) / nf;
    let spread = spread2.sqrt();
    if !(spread > 1e-12 * origin.abs().max()) || spread == 0.0 || !spread.is_finite() {
        return Err(Error::CoincidentPoints);
    }
    check_not_collinear(a, b, c)?;
    // Pass 2: the canonical points.
    out.clear();
    out.extend(rows.iter().map(|r| {
        let [x, y, _] = r.xyz();
        Vector2::new(x - origin.x, y - origin.y)
    }));
    Ok(Some(CanonicalFrame {
        origin,
        rotation: Matrix3::identity(),
        spread,
        plane_deviation: 0.0,
    }))
}

/// Collinear: the second principal spread of the 2×2 scatter `[[a, b], [b, c]]` vanishes
/// relative to the first.
fn check_not_collinear(a: f64, b: f64, c: f64) -> Result<()> {
    let disc = ((a - c) * (a - c) + 4.0 * b * b).sqrt();
    let l1 = 0.5 * (a + c + disc);
    let l2 = (a * c - b * b) / l1;
    if !(l2 > COLLINEARITY_TOLERANCE * l1) {
        return Err(Error::CollinearPoints);
    }
    Ok(())
}

/// Finds the canonical frame of `model` and writes the canonical 2D points into `out`.
///
/// Checks: finite values, not all coincident, not collinear, and (3D input) coplanar: the
/// largest distance to the plane fitted by SVD of the centred points at most `plane_tolerance`
/// × their RMS in-plane spread. The canonical points are the projections onto that plane.
/// All checks are relative to the data's spread.
pub fn canonicalize(
    model: ModelPoints<'_>,
    plane_tolerance: f64,
    out: &mut Vec<Vector2<f64>>,
) -> Result<CanonicalFrame> {
    // NaN-rejecting: a NaN tolerance would refuse every 3D model with a misleading deviation.
    if !(plane_tolerance >= 0.0) {
        return Err(Error::InvalidOption(format!(
            "plane_tolerance must be a number >= 0 (relative to the in-plane spread), got {plane_tolerance}"
        )));
    }
    let n = model.len();
    if let Some(frame) = canonicalize_level(model, out)? {
        return Ok(frame);
    }
    // From here on the points are finite (checked by canonicalize_level) and not all at one z.
    let mut sum = Vector3::zeros();
    for i in 0..n {
        sum += model.point(i);
    }
    let mut origin = sum / n as f64;
    // One correction pass makes the centroid exact to rounding even for large offsets.
    let mut corr = Vector3::zeros();
    for i in 0..n {
        corr += model.point(i) - origin;
    }
    origin += corr / n as f64;

    let mut cov = Matrix3::zeros();
    for i in 0..n {
        let d = model.point(i) - origin;
        cov += d * d.transpose();
    }
    let scale_abs = origin.abs().max();
    let spread2 = cov.trace() / n as f64;
    let spread = spread2.sqrt();
    if !(spread > 1e-12 * scale_abs) || spread == 0.0 || !spread.is_finite() {
        return Err(Error::CoincidentPoints);
    }

    // Normal: the right singular vector of the smallest singular value of the centred points.
    // The SVD of the data, not the eigenvectors of their scatter, so that the normal is exact to
    // ε·σ₁/σ₂ rather than ε·(σ₁/σ₂)²: an elongated set (σ₂ ≪ σ₁) on a tilted plane otherwise
    // gets a normal off by ~1e-10 and is refused as not coplanar.
    let rotation = {
        let inv = 1.0 / spread;
        let d =
            nalgebra::DMatrix::<f64>::from_fn(n, 3, |i, j| (model.point(i)[j] - origin[j]) * inv);
        let svd = d
            .try_svd(false, true, f64::EPSILON, 1000)
            .ok_or(Error::Numerical(
                "the SVD of the model points did not converge",
            ))?;
        let vt = svd
            .v_t
            .ok_or(Error::Numerical("the SVD of the model points failed"))?;
        let k = svd.singular_values.imin();
        let mut normal = Vector3::new(vt[(k, 0)], vt[(k, 1)], vt[(k, 2)]);
        normal.normalize_mut();
        if !normal.iter().all(|x| x.is_finite()) {
            return Err(Error::Numerical(
                "the model points' plane normal is not finite",
            ));
        }
        // Either normal is a valid canonical frame; n_z ≥ 0 gives Eq. 23's smallest rotation.
        if normal.z < 0.0 {
            normal = -normal;
        }
        rotation_z_to(&normal)
    };
    let mut frame = CanonicalFrame {
        origin,
        rotation,
        spread,
        plane_deviation: 0.0,
    };
    out.clear();
    out.reserve(n);
    let mut max_off = 0.0f64;
    let mut cov2 = nalgebra::Matrix2::zeros();
    let normal = rotation.column(2).into_owned();
    for i in 0..n {
        let p = model.point(i);
        let u = frame.to_canonical(&p);
        max_off = max_off.max((p - origin).dot(&normal).abs());
        cov2 += u * u.transpose();
        out.push(u);
    }
    // Relative to the in-plane spread: the RMS in-plane distance from the centroid.
    let in_plane = (cov2.trace() / n as f64).sqrt();
    let deviation = max_off / in_plane;
    if !(deviation <= plane_tolerance) {
        return Err(Error::NotPlanar {
            deviation,
            tolerance: plane_tolerance,
        });
    }
    frame.plane_deviation = deviation;
    check_not_collinear(cov2[(0, 0)], cov2[(0, 1)], cov2[(1, 1)])?;
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_z_to_is_proper_and_exact_at_z() {
        assert_eq!(rotation_z_to(&Vector3::z()), Matrix3::identity());
        for n in [
            Vector3::new(0.3, -0.5, 0.2),
            Vector3::new(0.3, -0.5, -0.2),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1e-9, -2e-9, -1.0),
            -Vector3::z(),
        ] {
            let n = n.normalize();
            let r = rotation_z_to(&n);
            assert!((r.column(2) - n).norm() < 1e-15, "{n:?}");
            assert!(
                (r.transpose() * r - Matrix3::identity()).norm() < 1e-14,
                "{n:?}"
            );
            assert!((r.determinant() - 1.0).abs() < 1e-14, "{n:?}");
        }
    }

    #[test]
    fn tilted_plane_points_map_onto_z0() {
        let n = Vector3::new(0.2, 0.9, -0.4).normalize();
        let r = rotation_z_to(&n.map(|x: f64| x.abs()).normalize());
        let pts: Vec<[f64; 3]> = (0..7)
            .map(|i| {
                let u = Vector3::new(
                    (i as f64 * 1.3).sin() * 4.0,
                    (i as f64 * 0.7).cos() * 3.0,
                    0.0,
                );
                let x = r * u + Vector3::new(10.0, -3.0, 7.0);
                [x.x, x.y, x.z]
            })
            .collect();
        let mut out = Vec::new();
        let f = canonicalize(ModelPoints::Spatial(&pts), 1e-9, &mut out).unwrap();
        for (p, u) in pts.iter().zip(&out) {
            let back = f.origin + f.rotation * Vector3::new(u.x, u.y, 0.0);
            assert!((back - Vector3::new(p[0], p[1], p[2])).norm() < 1e-12);
        }
        assert!((f.rotation.determinant() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn degenerate_models_are_rejected() {
        let mut out = Vec::new();
        let same = [[1.0, 2.0]; 5];
        assert_eq!(
            canonicalize(ModelPoints::Planar(&same), 1e-6, &mut out),
            Err(Error::CoincidentPoints)
        );
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]];
        assert_eq!(
            canonicalize(ModelPoints::Planar(&line), 1e-6, &mut out),
            Err(Error::CollinearPoints)
        );
        let cube = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert!(matches!(
            canonicalize(ModelPoints::Spatial(&cube), 1e-6, &mut out),
            Err(Error::NotPlanar { .. })
        ));
    }

    /// Seeded points of a 0.3-wide target off the origin, on z = 0.7.
    fn level_points(n: usize, name: &str) -> Vec<[f64; 3]> {
        let mut rng = crate::rng::SplitMix64::from_name(name);
        (0..n)
            .map(|_| [rng.range(2.0, 2.3), rng.range(-1.0, -0.7), 0.7])
            .collect()
    }

    #[test]
    fn the_level_lanes_are_the_sequential_moments_to_rounding() {
        for n in [4usize, 5, 6, 7, 8, 9, 13, 203] {
            let p = level_points(n, "level_lanes_sequential");
            let mut out = Vec::new();
            let f = canonicalize(ModelPoints::Spatial(&p), 1e-3, &mut out).unwrap();
            let mean = p
                .iter()
                .fold(Vector3::zeros(), |s, x| s + Vector3::from(*x))
                / n as f64;
            assert!((f.origin - mean).norm() < 1e-15 * mean.norm(), "n {n}");
            assert_eq!(f.origin.z, 0.7);
            assert_eq!(f.rotation, Matrix3::identity());
            let spread2: f64 = p
                .iter()
                .map(|x| (x[0] - mean.x).powi(2) + (x[1] - mean.y).powi(2))
                .sum::<f64>()
                / n as f64;
            assert!(
                (f.spread - spread2.sqrt()).abs() < 1e-12 * f.spread,
                "n {n}"
            );
            assert_eq!(out.len(), n);
            for (u, x) in out.iter().zip(&p) {
                assert_eq!(*u, Vector2::new(x[0] - f.origin.x, x[1] - f.origin.y));
            }
            // The same frame from the 2D layout.
            let planar: Vec<[f64; 2]> = p.iter().map(|x| [x[0], x[1]]).collect();
            let mut out2 = Vec::new();
            let f2 = canonicalize(ModelPoints::Planar(&planar), 1e-3, &mut out2).unwrap();
            assert_eq!(
                (f2.origin.x, f2.origin.y, f2.spread),
                (f.origin.x, f.origin.y, f.spread)
            );
            assert_eq!(out, out2);
        }
    }

    #[test]
    fn the_level_lanes_find_every_non_finite_and_off_level_point() {
        for n in [4usize, 5, 7, 8, 11] {
            for bad in [0, 1, n / 2, n - 1] {
                for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    for coordinate in 0..3 {
                        let mut p = level_points(n, "level_lanes_non_finite");
                        p[bad][coordinate] = value;
                        // A later off-level point too: the first non-finite index is named.
                        p[n - 1][2] += 1e-9;
                        assert_eq!(
                            canonicalize(ModelPoints::Spatial(&p), 1e-3, &mut Vec::new()),
                            Err(Error::NonFinite {
                                what: "object_points",
                                index: bad
                            }),
                            "n {n}, point {bad}, coordinate {coordinate}"
                        );
                    }
                }
                // One z off by one ulp leaves the level path (to the general one, which finds
                // the plane tilted by a rounding-level angle and still accepts it).
                let mut p = level_points(n, "level_lanes_off_level");
                p[bad][2] = f64::from_bits(p[bad][2].to_bits() + 1);
                assert_eq!(
                    canonicalize_level(ModelPoints::Spatial(&p), &mut Vec::new()),
                    Ok(None)
                );
                let f = canonicalize(ModelPoints::Spatial(&p), 1e-3, &mut Vec::new()).unwrap();
                assert!(
                    f.plane_deviation < 1e-12 && f.plane_deviation > 0.0,
                    "n {n}"
                );
            }
        }
    }

    #[test]
    fn the_avx2_level_frame_is_the_portable_one_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            for n in [4usize, 5, 6, 7, 8, 203] {
                let p = level_points(n, "level_avx2_bit_for_bit");
                let planar: Vec<[f64; 2]> = p.iter().map(|x| [x[0], x[1]]).collect();
                for model in [ModelPoints::Spatial(&p), ModelPoints::Planar(&planar)] {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    let portable = canonicalize_level_portable(model, &mut a).unwrap();
                    // SAFETY: AVX2 was detected above.
                    let avx2 = unsafe { canonicalize_level_avx2(model, &mut b) }.unwrap();
                    assert_eq!(portable, avx2, "n {n}");
                    assert_eq!(a, b, "n {n}");
                }
            }
        }
    }
}
