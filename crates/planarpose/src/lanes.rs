//! The one order in which the crate combines the lanes of a SIMD-style accumulation.
//!
//! The lane code (Harker–O'Leary's moment sums, the canonical frame's moments, the scoring of
//! candidates) keeps per-lane partial sums and combines them pairwise, `(l₀ + l₁) + (l₂ + l₃)`
//! and so on. Rust never contracts to FMA, so with this single order the AVX2 build and the
//! portable build give the same bits, which their tests require.

/// `(x₀ + x₁) + (x₂ + x₃)`, and so on for a power-of-two `N`: [`pairwise_sum`] of a fixed-size
/// array, unrolled (no recursion, so it inlines into the lane loops' callers).
#[inline(always)]
pub(crate) fn lane_sum<const N: usize>(x: &[f64; N]) -> f64 {
    debug_assert!(N.is_power_of_two());
    let mut v = *x;
    let mut width = N;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            v[i] = v[2 * i] + v[2 * i + 1];
        }
    }
    v[0]
}

/// `(s₀ + s₁) + (s₂ + s₃)`, and so on for any power-of-two length (0 for none): the order of
/// [`lane_sum`] over a slice.
pub(crate) fn pairwise_sum(s: &[f64]) -> f64 {
    match s {
        [] => 0.0,
        [x] => *x,
        _ => {
            let (a, b) = s.split_at(s.len() / 2);
            pairwise_sum(a) + pairwise_sum(b)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unrolled array form and the slice form add in the same order: equal bits on values
    /// whose sum depends on the order.
    #[test]
    fn lane_sum_is_pairwise_sum_bit_for_bit() {
        let mut rng = crate::rng::SplitMix64::from_name("lane_sum_is_pairwise_sum");
        for _ in 0..1000 {
            let x: [f64; 8] = std::array::from_fn(|_| {
                rng.range(-1.0, 1.0) * 10f64.powi(rng.range(-8.0, 8.0) as i32)
            });
            assert_eq!(lane_sum(&x).to_bits(), pairwise_sum(&x).to_bits());
            let y: [f64; 4] = x[..4].try_into().unwrap();
            assert_eq!(
                lane_sum(&y).to_bits(),
                ((x[0] + x[1]) + (x[2] + x[3])).to_bits()
            );
            let z: [f64; 2] = x[..2].try_into().unwrap();
            assert_eq!(lane_sum(&z).to_bits(), (x[0] + x[1]).to_bits());
        }
        assert_eq!(lane_sum(&[3.5]), 3.5);
        assert_eq!(pairwise_sum(&[]), 0.0);
    }
}
