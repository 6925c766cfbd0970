//! SimHash (Charikar 2002), the count proxy of #Exploration (Tang et al., NeurIPS 2017, §2.2)
//! for envs without discrete cells: φ(o) = sgn(A·o) ∈ {0, 1}^k with A a k × D matrix of
//! i.i.d. N(0, 1) entries, drawn once per run.
//!
//! Collisions, as documented there: two observations share bit b with probability
//! 1 − θ/π, θ the angle between them, so the code keeps distances between directions and
//! nothing else. Scaling an observation by c > 0 never changes its code; a zero vector and
//! every vector orthogonal to all k planes get all bits 0. More bits: fewer collisions.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::envs::EnvRng;

/// The most bits a code may have (one `u32`, the width of a [`crate::envs::CountKey`]'s cell).
pub const MAX_BITS: usize = 32;

/// A random-hyperplane hash of `dim`-long vectors into `bits`-bit codes.
#[derive(Debug, Clone, PartialEq)]
pub struct SimHash {
    dim: usize,
    /// `[bits × dim]`, row-major.
    planes: Vec<f32>,
}

impl SimHash {
    /// `bits` (1..=[`MAX_BITS`]) random planes in `dim` dimensions, drawn from `rng`.
    pub fn new(bits: usize, dim: usize, rng: &mut EnvRng) -> SimHash {
        assert!((1..=MAX_BITS).contains(&bits), "SimHash takes 1 to {MAX_BITS} bits, got {bits}");
        let planes = (0..bits * dim).map(|_| rng.sample::<f32, _>(StandardNormal)).collect();
        SimHash { dim, planes }
    }

    /// The code of `x`: bit b is set iff the b-th plane's dot product with `x` is positive.
    pub fn code(&self, x: &[f32]) -> u32 {
        debug_assert_eq!(x.len(), self.dim);
        self.planes.chunks_exact(self.dim).enumerate().fold(0, |code, (b, plane)| {
            let dot: f32 = plane.iter().zip(x).map(|(p, v)| p * v).sum();
            if dot > 0.0 { code | 1 << b } else { code }
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn codes_are_scale_free_and_bits_agree_as_the_angle_says() {
        let mut rng = EnvRng::seed_from_u64(3);
        let h = SimHash::new(32, 2, &mut rng);
        let x = [0.6, -0.2];
        assert_eq!(h.code(&x), h.code(&[3.0, -1.0]), "scaling by 5 keeps the code");
        assert_ne!(h.code(&x), h.code(&[-0.6, 0.2]), "the opposite direction flips every bit");
        assert_eq!(h.code(&x) ^ h.code(&[-0.6, 0.2]), u32::MAX);
        // Over many planes the share of equal bits is 1 − θ/π.
        let h = SimHash::new(32, 2, &mut rng);
        let trials = 200;
        for theta in [0.3f32, 1.0, 2.0] {
            let mut agree = 0;
            for k in 0..trials {
                let a = k as f32 * 0.7;
                let (u, v) = ([a.cos(), a.sin()], [(a + theta).cos(), (a + theta).sin()]);
                agree += 32 - (h.code(&u) ^ h.code(&v)).count_ones();
            }
            let share = agree as f32 / (32 * trials) as f32;
            let expected = 1.0 - theta / std::f32::consts::PI;
            assert!((share - expected).abs() < 0.04, "θ = {theta}: {share} vs {expected}");
        }
    }

    #[test]
    fn fewer_bits_merge_more_observations() {
        let mut rng = EnvRng::seed_from_u64(5);
        let points: Vec<[f32; 3]> =
            (0..500).map(|_| [rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, 0.2]).collect();
        let distinct = |bits| {
            let h = SimHash::new(bits, 3, &mut EnvRng::seed_from_u64(9));
            let mut codes: Vec<u32> = points.iter().map(|p| h.code(p)).collect();
            codes.sort_unstable();
            codes.dedup();
            codes.len()
        };
        let (d4, d16, d32) = (distinct(4), distinct(16), distinct(32));
        assert!(d4 <= 16 && d4 < d16 && d16 <= d32, "{d4} {d16} {d32}");
    }
}
