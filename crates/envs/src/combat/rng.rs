//! SMAClite's random stream: numpy's `Generator(PCG64(SeedSequence(seed)))`, as gymnasium's
//! `seeding.np_random(seed)` builds it, and `Generator.shuffle` of a list.
//!
//! SMAClite draws from it for one thing only: the order in which the live units take their
//! game step in each world tick (`research/smaclite.md` §11). The algorithms are numpy's
//! (`bit_generator.pyx` SeedSequence, `pcg64.h`, `_generator.pyx` shuffle and
//! `distributions.c` `random_interval`), re-implemented from their description; the tests hold
//! numpy's own outputs.

/// SeedSequence's hash constants (numpy `bit_generator.pyx`).
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
/// Words in SeedSequence's entropy pool.
const POOL_SIZE: usize = 4;
/// PCG64's 128-bit LCG multiplier.
const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// `SeedSequence(seed).pool`: numpy's mix of the seed's 32-bit words.
fn seed_pool(seed: u64) -> [u32; POOL_SIZE] {
    let low = seed as u32;
    let high = (seed >> 32) as u32;
    // The seed's little-endian 32-bit words, without leading zero words (0 is one word).
    let words: &[u32] = if high == 0 { &[low] } else { &[low, high] };
    let mut hash_const = INIT_A;
    let mut hashmix = |mut v: u32| {
        v ^= hash_const;
        hash_const = hash_const.wrapping_mul(MULT_A);
        v = v.wrapping_mul(hash_const);
        v ^ (v >> 16)
    };
    let mix = |x: u32, y: u32| {
        let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> 16)
    };
    let mut pool = [0u32; POOL_SIZE];
    for (i, p) in pool.iter_mut().enumerate() {
        *p = hashmix(words.get(i).copied().unwrap_or(0));
    }
    for src in 0..POOL_SIZE {
        for dst in 0..POOL_SIZE {
            if src != dst {
                let h = hashmix(pool[src]);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    pool
}

/// `SeedSequence(seed).generate_state(4, np.uint64)`.
fn generate_state(seed: u64) -> [u64; 4] {
    let pool = seed_pool(seed);
    let mut hash_const = INIT_B;
    let mut words = [0u32; 8];
    for (k, w) in words.iter_mut().enumerate() {
        let mut v = pool[k % POOL_SIZE] ^ hash_const;
        hash_const = hash_const.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hash_const);
        *w = v ^ (v >> 16);
    }
    std::array::from_fn(|j| u64::from(words[2 * j]) | u64::from(words[2 * j + 1]) << 32)
}

/// numpy's PCG64 bit generator (XSL-RR output), with its buffered 32-bit draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
    /// The upper half of the last 64-bit draw, kept for the next 32-bit draw.
    buffered: Option<u32>,
}

impl Pcg64 {
    /// `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))`, the generator
    /// gymnasium's `seeding.np_random(seed)` returns.
    pub fn from_seed(seed: u64) -> Self {
        let g = generate_state(seed);
        let init_state = u128::from(g[0]) << 64 | u128::from(g[1]);
        let init_seq = u128::from(g[2]) << 64 | u128::from(g[3]);
        let mut rng = Pcg64 { state: 0, inc: init_seq << 1 | 1, buffered: None };
        rng.step();
        rng.state = rng.state.wrapping_add(init_state);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let folded = (self.state >> 64) as u64 ^ self.state as u64;
        folded.rotate_right((self.state >> 122) as u32)
    }

    /// The next 32 random bits: the low half of a fresh 64-bit draw, then its high half.
    pub fn next_u32(&mut self) -> u32 {
        if let Some(high) = self.buffered.take() {
            return high;
        }
        let n = self.next_u64();
        self.buffered = Some((n >> 32) as u32);
        n as u32
    }

    /// A uniform integer in `0..=max` by masked rejection (numpy `random_interval`).
    fn interval(&mut self, max: u32) -> u32 {
        if max == 0 {
            return 0;
        }
        let mask = u32::MAX >> max.leading_zeros();
        loop {
            let v = self.next_u32() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `Generator.shuffle(list)`: Fisher–Yates from the last element down.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.interval(i as u32) as usize;
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // numpy 1.26's values (research/smaclite.md §11).

    #[test]
    fn seed_sequence_matches_numpy() {
        assert_eq!(seed_pool(0), [0xfe40eb07, 0x4f363a36, 0x4eb2009d, 0xc89a7aa7]);
        assert_eq!(
            generate_state(0),
            [0xdb2cd7e7b0f478be, 0xabf4641a2c71ba49, 0x20c6ed6d9d7b8d41, 0x2c4099de223c39d4]
        );
    }

    #[test]
    fn pcg64_matches_numpy() {
        let mut r = Pcg64::from_seed(0);
        assert_eq!(r.state, 0x1aa1b5345996452d09585eb7a69561e3);
        assert_eq!(r.inc, 0x418ddadb3af71a82588133bc447873a9);
        assert_eq!(r.next_u64(), 0xa30febcfd9c2825f);
        assert_eq!(r.next_u64(), 0x4510bdf882d9d721);
    }

    #[test]
    fn shuffles_match_numpy() {
        let expect = [
            (
                0,
                [[3, 2, 5, 4, 0, 1], [4, 5, 1, 2, 0, 3]],
                [10, 9, 14, 4, 2, 12, 6, 15, 3, 11, 8, 0, 13, 7, 5, 1],
            ),
            (
                1,
                [[4, 0, 2, 1, 5, 3], [2, 3, 5, 4, 0, 1]],
                [1, 7, 15, 8, 0, 9, 4, 6, 5, 13, 11, 2, 14, 12, 10, 3],
            ),
        ];
        for (seed, sixes, sixteen) in expect {
            let mut r = Pcg64::from_seed(seed);
            for six in sixes {
                let mut v: Vec<u32> = (0..6).collect();
                r.shuffle(&mut v);
                assert_eq!(v, six, "seed {seed}");
            }
            let mut v: Vec<u32> = (0..16).collect();
            r.shuffle(&mut v);
            assert_eq!(v, sixteen, "seed {seed}");
        }
    }
}
