//! Deterministic seeding: every random stream is derived from the run seed.

use rand::SeedableRng;

/// The random generator used by every environment (xoshiro256++, seeded by SplitMix64).
pub type EnvRng = rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64 finaliser: a bijective mix of 64 bits (Steele, Lea, Flood 2014).
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of stream `index` of a run with seed `seed` (distinct streams for distinct indices).
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    splitmix64(splitmix64(seed) ^ splitmix64(index.wrapping_add(0x5EED)))
}

/// The generator of stream `index` of a run with seed `seed`.
pub fn env_rng(seed: u64, index: u64) -> EnvRng {
    EnvRng::seed_from_u64(derive_seed(seed, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_index_and_seed() {
        let a = derive_seed(7, 0);
        assert_eq!(a, derive_seed(7, 0));
        assert_ne!(a, derive_seed(7, 1));
        assert_ne!(a, derive_seed(8, 0));
    }
}
