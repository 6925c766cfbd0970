//! [`Counter`]: integer counts by `u64` key, with a deterministic hasher and a sorted,
//! serialisable form (so checkpoints of identical runs are identical).

use std::collections::HashMap;
use std::hash::BuildHasherDefault;

/// Counts by key.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Counter {
    counts: HashMap<u64, u32, BuildHasherDefault<std::hash::DefaultHasher>>,
}

impl Counter {
    /// The count of `key` (0 if never counted).
    pub fn get(&self, key: u64) -> u32 {
        self.counts.get(&key).copied().unwrap_or(0)
    }

    /// Adds `by` to the count of `key`.
    pub fn add(&mut self, key: u64, by: u32) {
        *self.counts.entry(key).or_insert(0) += by;
    }

    /// Subtracts `by` from the count of `key`, dropping keys that reach 0.
    ///
    /// # Panics
    /// If the count is below `by` (a caller's bookkeeping error).
    pub fn sub(&mut self, key: u64, by: u32) {
        let c = self.counts.get_mut(&key).filter(|c| **c >= by).expect("a count never goes below 0");
        *c -= by;
        if *c == 0 {
            self.counts.remove(&key);
        }
    }

    /// Number of keys with a non-zero count.
    pub fn len(&self) -> usize {
        self.counts.len()
    }

    /// `(key, count)` pairs in key order.
    pub fn sorted(&self) -> Vec<(u64, u32)> {
        let mut pairs: Vec<(u64, u32)> = self.counts.iter().map(|(&k, &c)| (k, c)).collect();
        pairs.sort_unstable();
        pairs
    }

    /// The counter holding `pairs` (keys may repeat; their counts add).
    pub fn from_pairs(pairs: &[(u64, u32)]) -> Counter {
        let mut c = Counter::default();
        for &(k, n) in pairs {
            c.add(k, n);
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_subtract_and_round_trip_sorted() {
        let mut c = Counter::default();
        c.add(7, 2);
        c.add(3, 1);
        c.add(7, 1);
        assert_eq!((c.get(7), c.get(3), c.get(9)), (3, 1, 0));
        c.sub(3, 1);
        assert_eq!((c.len(), c.get(3)), (1, 0));
        c.add(1, 4);
        assert_eq!(c.sorted(), vec![(1, 4), (7, 3)]);
        assert_eq!(Counter::from_pairs(&c.sorted()), c);
    }
}
