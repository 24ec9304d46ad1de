//! The square-marker kernel over many markers, four per step (IPPE, Collins & Bartoli, IJCV
//! 2014, §5.3; the per-marker kernel is `square.rs`).
//!
//! Contract: M markers' corners (OpenCV's SOLVEPNP_IPPE_SQUARE order), one side and one camera
//! → each marker's [`solve_square`](crate::solve_square) result written into the caller's slot,
//! the same values bit for bit and the same typed errors, with no allocation per marker.
//!
//! Structure of arrays: each step holds four markers, one per lane of [`F4`], and runs
//! `square.rs`'s operations in the same order on all four — the closed-form square homography,
//! `v` and `J` at the centre (Eqs. 13–14), Algorithm 1 (Eqs. 22–24, `ippe::ippe`) with its sign
//! conventions as branch-free selects, both translations of Eq. 36 on the diagonals, both RMS
//! and the candidate order. Rust never contracts to FMA, so equal operations give equal bits.
//! A lane that any test of the scalar path would refuse, that is near fronto-parallel (where
//! the scalar path polishes), or whose values leave the range the lane code mirrors exactly,
//! is flagged and redone by the scalar kernel: results and errors per marker are those of a
//! single call. Pinhole corners are normalised in lanes (`K⁻¹`); with distortion, the corners
//! of 64 markers at a time are undistorted in one `Camera::normalize_all` pass (per point the
//! same bits as a single call's padded pass), and the candidates are scored through the lens
//! model's own projection lane by lane (`Camera::with_projection`), the sums in lanes.
//!
//! The lane type is written here rather than taken from `wide`: `wide` picks its width when
//! the crate is compiled (two 128-bit halves without `-C target-feature=+avx`), while this
//! crate is built portable and chooses AVX2 at run time (as `camera.rs` and `square.rs` do);
//! plain per-lane array code inside a `#[target_feature(enable = "avx2")]` function is what
//! LLVM turns into 256-bit instructions (checked in the assembly: the divisions and square
//! roots are `vdivpd`/`vsqrtpd` on ymm registers, a few split into xmm halves).

use crate::camera::{Camera, WithProjection};
use crate::error::Result;
use crate::ippe::{FRONTO_PARALLEL_TILT, IN_RANGE_J, IN_RANGE_V};
use crate::pose::{Candidate, Pose, Solution};
use crate::square;
use nalgebra::{Matrix3, Vector2, Vector3};
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Markers per step.
const LANES: usize = 4;

/// Markers whose corners are undistorted in one pass (`Camera::normalize_all`'s 8-lane chunks
/// over the whole block instead of a padded pass per marker).
const BLOCK: usize = 64;

/// Four `f64`, one per marker; every operation lane by lane (IEEE, so each lane's bits are
/// those of the scalar operation).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct F4([f64; LANES]);

/// Per-lane truth: all ones or all zeros, so a select is three bitwise operations.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct M4([u64; LANES]);

/// `[e(0), e(1), …]` written out: `std::array::from_fn` and `<[T; N]>::map` are not always
/// inlined, and out of line they would lose the caller's AVX2.
macro_rules! each {
    (2, |$i:ident| $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
        ]
    };
    (3, |$i:ident| $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
        ]
    };
    (4, |$i:ident| $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
            {
                let $i = 3;
                $e
            },
        ]
    };
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4([
                    self.0[0] $op o.0[0],
                    self.0[1] $op o.0[1],
                    self.0[2] $op o.0[2],
                    self.0[3] $op o.0[3],
                ])
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                self $op F4::splat(o)
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4::splat(self) $op o
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        self.map(|x| -x)
    }
}

macro_rules! compare {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        fn $name(self, o: impl Into<F4>) -> M4 {
            let o = o.into();
            M4(each!(4, |l| if self.0[l] $op o.0[l] { u64::MAX } else { 0 }))
        }
    };
}

impl From<f64> for F4 {
    #[inline(always)]
    fn from(x: f64) -> F4 {
        F4::splat(x)
    }
}

impl F4 {
    #[inline(always)]
    fn splat(x: f64) -> F4 {
        F4([x; LANES])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F4 {
        F4([f(self.0[0]), f(self.0[1]), f(self.0[2]), f(self.0[3])])
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        self.map(f64::abs)
    }
    /// `f64::max` per lane.
    #[inline(always)]
    fn max(self, o: F4) -> F4 {
        F4(each!(4, |l| self.0[l].max(o.0[l])))
    }
    compare!(lt, <);
    compare!(gt, >);
    compare!(ge, >=);
    compare!(le, <=);
    compare!(eq, ==);
    /// `|x| < bound` (false for NaN).
    #[inline(always)]
    fn bounded(self, bound: f64) -> M4 {
        self.abs().lt(bound)
    }
}

impl M4 {
    #[inline(always)]
    fn select(self, yes: F4, no: F4) -> F4 {
        F4(each!(4, |l| f64::from_bits(
            (yes.0[l].to_bits() & self.0[l]) | (no.0[l].to_bits() & !self.0[l])
        )))
    }
    #[inline(always)]
    fn lane(self, l: usize) -> bool {
        self.0[l] != 0
    }
    #[inline(always)]
    fn none() -> M4 {
        M4([0; LANES])
    }
}

impl BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, o: M4) -> M4 {
        M4(each!(4, |l| self.0[l] | o.0[l]))
    }
}

impl BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, o: M4) -> M4 {
        M4(each!(4, |l| self.0[l] & o.0[l]))
    }
}

impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        M4(each!(4, |l| !self.0[l]))
    }
}

/// A 2-vector of lanes.
#[derive(Clone, Copy)]
struct V2 {
    x: F4,
    y: F4,
}

impl V2 {
    #[inline(always)]
    fn sub(self, o: V2) -> V2 {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
    #[inline(always)]
    fn add(self, o: V2) -> V2 {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
    #[inline(always)]
    fn scale(self, k: F4) -> V2 {
        V2 {
            x: self.x * k,
            y: self.y * k,
        }
    }
    /// nalgebra's `dot` of two 2-vectors: `x·x' + y·y'`.
    #[inline(always)]
    fn dot(self, o: V2) -> F4 {
        self.x * o.x + self.y * o.y
    }
}

/// Rotations (row-major, `r[i][j]` = R(i, j)) and translations of four markers' two
/// candidates, in Algorithm 2's order, and the lanes the lane code could not settle.
struct LanePoses {
    r: [[[F4; 3]; 3]; 2],
    t: [[F4; 3]; 2],
    /// Lanes for the scalar kernel.
    redo: M4,
    /// Lanes with a NaN in a pose entry.
    nan: M4,
}

/// `square::poses` for four markers whose corners are seen at the normalised points `q`
/// (`q[k]`: corner k of each lane), and `ippe::ippe_in_range` inside it, operation for
/// operation.
#[inline(always)]
fn poses(q: &[V2; 4], side: f64) -> LanePoses {
    let [q0, q1, q2, q3] = *q;
    let d1 = q1.sub(q2);
    let d2 = q3.sub(q2);
    let d3 = q0.sub(q1).add(q2).sub(q3);
    let den = d1.x * d2.y - d2.x * d1.y;
    let (g02, g13) = (q0.sub(q2), q1.sub(q3));
    let extent = g02.dot(g02).max(g13.dot(g13));
    let mut redo = !den.abs().gt(1e-14 * extent) | !den.bounded(f64::INFINITY);
    let inv_den = 1.0 / den;
    let g = (d3.x * d2.y - d2.x * d3.y) * inv_den;
    let k = (d1.x * d3.y - d3.x * d1.y) * inv_den;
    let a = q1.sub(q0).add(q1.scale(g));
    let b = q3.sub(q0).add(q3.scale(k));
    let centre = a.add(b).scale(F4::splat(0.5)).add(q0);
    let w = 0.5 * g + 0.5 * k + 1.0;
    redo = redo
        | !w.abs()
            .gt(1e-14 * centre.x.abs().max(centre.y.abs()).max(w.abs()));
    let iw = 1.0 / w;
    let inv_s = 1.0 / side;
    let sw = inv_s * iw;
    let v = centre.scale(iw);
    let (h20, h21) = (g * sw, -k * sw);
    let (c0, c1) = (a.scale(sw), V2 { x: -b.x, y: -b.y }.scale(sw));
    // Eq. 14 at u0 = 0; J row-major.
    let j = [
        [c0.x - h20 * v.x, c1.x - h21 * v.x],
        [c0.y - h20 * v.y, c1.y - h21 * v.y],
    ];
    // Every entry of v and J finite covers the scalar path's finiteness tests on v, H and J
    // (a non-finite input to J shows in J) and ippe's own.
    for x in [v.x, v.y, j[0][0], j[0][1], j[1][0], j[1][1]] {
        redo = redo | !x.bounded(f64::INFINITY);
    }
    // The image's spread and mean from the diagonals (square::poses).
    let q_spread2 = 0.5 * (g02.dot(g02) + g13.dot(g13)) + 0.25 * d3.dot(d3);
    let q_mean = q0.add(q1).add(q2).add(q3).scale(F4::splat(0.25));
    let half = 0.5 * side;
    let u_spread2 = 8.0 * half * half;
    // ippe::in_range and square::SIDE_RANGE; lanes outside them take the scalar kernel's
    // general forms.
    let j_l1 = j[0][0].abs() + j[0][1].abs() + j[1][0].abs() + j[1][1].abs();
    redo = redo
        | !(v.x.abs() + v.y.abs()).le(IN_RANGE_V)
        | !j_l1.ge(IN_RANGE_J.0)
        | !j_l1.le(IN_RANGE_J.1);
    if !(side >= square::SIDE_RANGE.0 && side <= square::SIDE_RANGE.1) {
        redo = !M4::none();
    }
    // The scalar kernel's squared test of J = 0 relative to the data.
    let j_norm2 = j[0][0] * j[0][0] + j[1][0] * j[1][0] + (j[0][1] * j[0][1] + j[1][1] * j[1][1]);
    redo = redo | !(j_norm2 * u_spread2).gt(1e-24 * q_spread2) | !q_spread2.gt(0.0);

    let s = (1.0 + v.dot(v)).sqrt();
    let s1 = 1.0 + s;
    let r = 1.0 / (s * s1);
    let (m00, m01, m11) = (s1 + v.y * v.y, -(v.x * v.y), s1 + v.x * v.x);
    let a00 = m00 * j[0][0] + m01 * j[1][0];
    let a01 = m00 * j[0][1] + m01 * j[1][1];
    let a10 = m01 * j[0][0] + m11 * j[1][0];
    let a11 = m01 * j[0][1] + m11 * j[1][1];
    let (e, f) = (0.5 * (a00 + a11), 0.5 * (a00 - a11));
    let (gg, h) = (0.5 * (a10 + a01), 0.5 * (a10 - a01));
    let big_p = (e * e + h * h).sqrt();
    let big_q = (f * f + gg * gg).sqrt();
    let sigma1 = big_p + big_q;
    let gamma = sigma1 * r;
    redo = redo | !gamma.gt(0.0);
    let (zr, zi) = (f * e + gg * h, gg * e - f * h);
    let zn = big_p * big_q;
    let upper = zr.ge(0.0);
    let (cw, sw) = (upper.select(zr + zn, zi), upper.select(zi, zn - zr));
    let w2 = cw * cw + sw * sw;
    let turned = w2.gt(0.0);
    let (cw, sw, wn) = (
        turned.select(cw, F4::splat(1.0)),
        turned.select(sw, F4::splat(0.0)),
        turned.select(w2.sqrt(), F4::splat(1.0)),
    );
    let root_pq = zn.sqrt();
    let inv = 1.0 / (sigma1 * wn);
    let ig = wn * inv;
    let rho = 2.0 * root_pq * ig;
    redo = redo | !rho.ge(FRONTO_PARALLEL_TILT);
    let k = 2.0 * root_pq * inv;
    let (bx, by) = (-sw * k, cw * k);
    // The paper's sign convention: first component of b non-negative.
    let flip = bx.lt(0.0) | (bx.eq(0.0) & by.lt(0.0));
    let (bx, by) = (flip.select(-bx, bx), flip.select(-by, by));
    let (r00, r01, r10, r11) = (a00 * ig, a01 * ig, a10 * ig, a11 * ig);
    // c3 = c1 × c2 (nalgebra's cross).
    let c3 = [
        r10 * by - bx * r11,
        bx * r01 - r00 * by,
        r00 * r11 - r10 * r01,
    ];
    // R1, R2 = R_v·R̃₁,₂ from their shared parts.
    let inv_s = s1 * r;
    let (b00, b01, b11) = (m00 * r, m01 * r, m11 * r);
    let n = [v.x * inv_s, v.y * inv_s, inv_s];
    let pv = [[b00, b01], [b01, b11], [-n[0], -n[1]]];
    let parts = each!(3, |i| {
        let x0 = pv[i][0] * r00 + pv[i][1] * r10;
        let x1 = pv[i][0] * r01 + pv[i][1] * r11;
        let (y0, y1) = (n[i] * bx, n[i] * by);
        let z = pv[i][0] * c3[0] + pv[i][1] * c3[1];
        (x0, x1, y0, y1, n[i] * c3[2], z)
    });
    let rot = [
        each!(3, |i| {
            let (x0, x1, y0, y1, nz, z) = parts[i];
            [x0 + y0, x1 + y1, nz + z]
        }),
        each!(3, |i| {
            let (x0, x1, y0, y1, nz, z) = parts[i];
            [x0 - y0, x1 - y1, nz - z]
        }),
    ];

    // Eq. 36 on the diagonals (square::DiagonalMoments).
    let s0 = g02.dot(q0.sub(q_mean).add(q2));
    let s1 = g13.dot(q1.sub(q_mean).add(q3));
    let inv_spread2 = 1.0 / q_spread2;
    let t = each!(2, |c| {
        let r = rot[c];
        let (e, f) = corner_images(&r, half);
        let t3 =
            (e[0] * g02.x + e[1] * g02.y + f[0] * g13.x + f[1] * g13.y - e[2] * s0 - f[2] * s1)
                * inv_spread2;
        [
            (g02.x * e[2] + g13.x * f[2]) * 0.25 + q_mean.x * t3,
            (g02.y * e[2] + g13.y * f[2]) * 0.25 + q_mean.y * t3,
            t3,
        ]
    });
    // NaN propagates through a sum: one test per lane for all 24 entries.
    let mut sum = F4::splat(0.0);
    for c in 0..2 {
        for row in &rot[c] {
            for x in row {
                sum = sum + *x;
            }
        }
        for x in &t[c] {
            sum = sum + *x;
        }
    }
    let nan = !sum.eq(sum);
    LanePoses {
        r: rot,
        t,
        redo,
        nan,
    }
}

/// `square::corner_images`: `R·(−h, h, 0)` and `R·(h, h, 0)`.
#[inline(always)]
fn corner_images(r: &[[F4; 3]; 3], half: f64) -> ([F4; 3], [F4; 3]) {
    let x = each!(3, |i| r[i][0] * half);
    let y = each!(3, |i| r[i][1] * half);
    (each!(3, |i| y[i] - x[i]), each!(3, |i| y[i] + x[i]))
}

/// One lane's candidate pose out of the lane arrays.
#[inline(always)]
fn lane_pose(p: &LanePoses, c: usize, l: usize) -> Pose {
    let r = &p.r[c];
    Pose::new(
        Matrix3::new(
            r[0][0].0[l],
            r[0][1].0[l],
            r[0][2].0[l],
            r[1][0].0[l],
            r[1][1].0[l],
            r[1][2].0[l],
            r[2][0].0[l],
            r[2][1].0[l],
            r[2][2].0[l],
        ),
        Vector3::new(p.t[c][0].0[l], p.t[c][1].0[l], p.t[c][2].0[l]),
    )
}

/// The squared distance of observations `o` from the projections of camera-frame corners `X`,
/// lane by lane (the scalar kernel's formula). A trait with inlined methods, not a closure: a
/// closure called from a loop is compiled out of line, and out of line it would lose AVX2.
trait SquaredError {
    fn squared_error(&self, x: &[F4; 3], o: &V2) -> F4;
}

/// The pinhole camera's `K` inline (`square::solve_pixels_portable`'s formula).
struct Pinhole([f64; 5]);

impl SquaredError for Pinhole {
    #[inline(always)]
    fn squared_error(&self, x: &[F4; 3], o: &V2) -> F4 {
        let [k00, k01, k02, k11, k12] = self.0;
        let iz = 1.0 / x[2];
        let (qx, qy) = (x[0] * iz, x[1] * iz);
        let dx = k00 * qx + k01 * qy + k02 - o.x;
        let dy = k11 * qy + k12 - o.y;
        dx * dx + dy * dy
    }
}

/// A lens model's projection (`Camera::with_projection`'s), one lane at a time.
struct Through<'a, P>(&'a P);

impl<P: Fn(&Vector3<f64>) -> Vector2<f64>> SquaredError for Through<'_, P> {
    #[inline(always)]
    fn squared_error(&self, x: &[F4; 3], o: &V2) -> F4 {
        // A loop over the lanes rather than four written-out copies: LLVM compiles it tighter
        // (8 coefficients: 1,283 → 1,207 instructions per marker; 5: 1,125 → 1,112).
        let mut e = [0.0; LANES];
        for (l, e) in e.iter_mut().enumerate() {
            let v = (self.0)(&Vector3::new(x[0].0[l], x[1].0[l], x[2].0[l]));
            *e = (v - Vector2::new(o.x.0[l], o.y.0[l])).norm_squared();
        }
        F4(e)
    }
}

/// `square::score_one` in lanes: the RMS and whether all four corners are in front.
#[inline(always)]
fn score_lanes(
    p: &LanePoses,
    c: usize,
    half: f64,
    px: &[V2; 4],
    error: &impl SquaredError,
) -> (F4, M4) {
    let (e, f) = corner_images(&p.r[c], half);
    let t = p.t[c];
    let corners: [[F4; 3]; 4] = [
        each!(3, |i| t[i] + e[i]),
        each!(3, |i| t[i] + f[i]),
        each!(3, |i| t[i] - e[i]),
        each!(3, |i| t[i] - f[i]),
    ];
    let mut sum = F4::splat(0.0);
    let mut in_front = !M4::none();
    for (x, o) in corners.iter().zip(px) {
        // reprojection::Fit: z = 0 makes the sum infinite (the lane is then redone).
        in_front = in_front & x[2].gt(0.0);
        sum = sum + error.squared_error(x, o);
    }
    ((sum * 0.25).sqrt(), in_front)
}

/// Both candidates of four markers scored through `camera`: (RMS, in front) of each.
#[inline(always)]
fn score_both(p: &LanePoses, half: f64, px: &[V2; 4], camera: &Camera) -> [(F4, M4); 2] {
    if camera.distortion.is_zero() {
        let k = &camera.k;
        let pinhole = Pinhole([k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]]);
        return [
            score_lanes(p, 0, half, px, &pinhole),
            score_lanes(p, 1, half, px, &pinhole),
        ];
    }
    /// The lens model's projection lane by lane (monomorphised per model), the rest in lanes.
    struct Scorer<'a> {
        p: &'a LanePoses,
        half: f64,
        px: &'a [V2; 4],
    }
    impl WithProjection for Scorer<'_> {
        type Output = [(F4, M4); 2];
        #[inline(always)]
        fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> [(F4, M4); 2] {
            let through = Through(&project);
            [
                score_lanes(self.p, 0, self.half, self.px, &through),
                score_lanes(self.p, 1, self.half, self.px, &through),
            ]
        }
    }
    camera.with_projection(Scorer { p, half, px })
}

/// Solves four markers (`pixels[l]`, lane `l`, of which the first `pixels.len()` are real;
/// `q[k]` their normalised corner `k`; `px` the same pixels in lanes), handing marker `l`'s
/// result to `emit(l, _)`.
#[inline(always)]
fn solve_step(
    pixels: &[[[f64; 2]; 4]],
    q: &[V2; 4],
    px: &[V2; 4],
    mut redo: M4,
    side: f64,
    camera: &Camera,
    emit: &mut impl FnMut(usize, Result<Solution>),
) {
    let p = poses(q, side);
    redo = redo | p.redo;
    // Every pose entry well inside the finite range: the scalar kernel's finiteness test of the
    // candidates (a sum of the entries) then passes too.
    let mut largest = F4::splat(0.0);
    for c in 0..2 {
        for row in &p.r[c] {
            for x in row {
                largest = largest.max(x.abs());
            }
        }
        for x in &p.t[c] {
            largest = largest.max(x.abs());
        }
    }
    // f64::max ignores a NaN operand: the NaN test is separate.
    redo = redo | !largest.lt(1e300) | p.nan;
    let [(rms0, front0), (rms1, front1)] = score_both(&p, 0.5 * side, px, camera);
    redo = redo | !rms0.bounded(1e300) | !rms1.bounded(1e300);
    let swap = rms1.lt(rms0);
    for (l, c) in pixels.iter().enumerate() {
        if redo.lane(l) {
            emit(l, square::solve_pixels(c, side, camera));
            continue;
        }
        let a = Candidate {
            pose: lane_pose(&p, 0, l),
            rms: rms0.0[l],
            in_front: front0.lane(l),
        };
        let b = Candidate {
            pose: lane_pose(&p, 1, l),
            rms: rms1.0[l],
            in_front: front1.lane(l),
        };
        emit(
            l,
            Ok(Solution {
                candidates: if swap.lane(l) { [b, a] } else { [a, b] },
                plane_deviation: 0.0,
            }),
        );
    }
}

/// The pixels of up to four markers in lanes (padding lanes repeat the last marker).
#[inline(always)]
fn pixel_lanes(pixels: &[[[f64; 2]; 4]]) -> [V2; 4] {
    let last = pixels.len() - 1;
    each!(4, |i| V2 {
        x: F4(each!(4, |l| pixels[l.min(last)][i][0])),
        y: F4(each!(4, |l| pixels[l.min(last)][i][1])),
    })
}

/// [`solve_square`](crate::solve_square) for every marker of `corners` (pixels, each marker's 4
/// corners in OpenCV's SOLVEPNP_IPPE_SQUARE order, all of side `side` seen by `camera`):
/// `out[i]` receives marker `i`'s result, equal bit for bit to the single call's (its error
/// too). No allocation per marker (one buffer per call for the undistorted corners when the
/// camera has distortion).
///
/// # Panics
/// If `out.len() != corners.len()`.
pub fn solve_square_batch(
    corners: &[[[f64; 2]; 4]],
    side: f64,
    camera: &Camera,
    out: &mut [Result<Solution>],
) {
    assert_eq!(corners.len(), out.len(), "one output slot per marker");
    solve_square_batch_with(corners, side, camera, |i, r| out[i] = r);
}

/// [`solve_square_batch`] handing each marker's result to `emit(i, result)` (in order of `i`)
/// instead of a slice, so that a caller with its own output layout (the Python binding's
/// arrays) writes it once.
pub fn solve_square_batch_with(
    corners: &[[[f64; 2]; 4]],
    side: f64,
    camera: &Camera,
    mut emit: impl FnMut(usize, Result<Solution>),
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above, cached by std).
        return unsafe { batch_avx2(corners, side, camera, &mut emit) };
    }
    batch_portable(corners, side, camera, &mut emit)
}

/// [`solve_square_batch_with`] compiled for AVX2: the lane code becomes 256-bit instructions.
/// Rust never contracts to FMA, so the bits are the portable build's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2(
    corners: &[[[f64; 2]; 4]],
    side: f64,
    camera: &Camera,
    emit: &mut impl FnMut(usize, Result<Solution>),
) {
    batch_portable(corners, side, camera, emit)
}

#[inline(always)]
fn batch_portable(
    corners: &[[[f64; 2]; 4]],
    side: f64,
    camera: &Camera,
    emit: &mut impl FnMut(usize, Result<Solution>),
) {
    // A side the scalar kernel refuses fails every marker the same way.
    if !(side > 0.0 && side.is_finite() && (1.0 / side).is_finite()) {
        for (i, c) in corners.iter().enumerate() {
            emit(i, square::solve_pixels(c, side, camera));
        }
        return;
    }
    if camera.distortion.is_zero() {
        // Camera::normalize of the pinhole (K⁻¹, never an error), in lanes.
        let ki = camera.k_inv();
        let (i00, i01, i02, i11, i12) =
            (ki[(0, 0)], ki[(0, 1)], ki[(0, 2)], ki[(1, 1)], ki[(1, 2)]);
        for (s, pix) in corners.chunks(LANES).enumerate() {
            let px = pixel_lanes(pix);
            // The scalar kernel's first test: finite corners.
            let mut redo = M4::none();
            for p in &px {
                redo = redo | !p.x.bounded(f64::INFINITY) | !p.y.bounded(f64::INFINITY);
            }
            let q = each!(4, |i| V2 {
                x: i00 * px[i].x + i01 * px[i].y + i02,
                y: i11 * px[i].y + i12,
            });
            solve_step(pix, &q, &px, redo, side, camera, &mut |l, r| {
                emit(LANES * s + l, r)
            });
        }
        return;
    }
    // With distortion: a block's corners undistorted in one pass; a block the pass refuses
    // (a non-finite corner, a point without preimage) goes marker by marker.
    let mut normalized: Vec<Vector2<f64>> = Vec::with_capacity(4 * BLOCK.min(corners.len()));
    for (b, block) in corners.chunks(BLOCK).enumerate() {
        let first = BLOCK * b;
        if camera
            .normalize_all(block.as_flattened(), &mut normalized)
            .is_err()
        {
            for (i, c) in block.iter().enumerate() {
                emit(first + i, square::solve_pixels(c, side, camera));
            }
            continue;
        }
        for (s, pix) in block.chunks(LANES).enumerate() {
            let last = pix.len() - 1;
            let at = |l: usize, i: usize| normalized[4 * (LANES * s + l.min(last)) + i];
            let q: [V2; 4] = each!(4, |i| V2 {
                x: F4(each!(4, |l| at(l, i).x)),
                y: F4(each!(4, |l| at(l, i).y)),
            });
            let px = pixel_lanes(pix);
            solve_step(pix, &q, &px, M4::none(), side, camera, &mut |l, r| {
                emit(first + LANES * s + l, r)
            });
        }
    }
}
