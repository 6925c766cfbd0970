//! ExplabOff's superior/inferior experience split (`run_mec_offloading_alg.py`,
//! `ma_utils.embedding_Buffer`, `rank_storage`; the scheme of PMIC, Li et al. ICML 2022):
//! every finished episode's (state, joint action) samples go to the good buffer when its return
//! beats the mean of the last `window` episode returns and is at least the lowest return kept
//! in the good buffer (ExplabOff's threshold is the larger of the two; a tie with the lowest
//! kept return counts as superior here, or an env with few distinct returns, such as a 0/1
//! success reward, would never admit a second episode), else to the bad one. The good buffer then drops entries below that moving mean and, over
//! capacity, its lowest-return entries; the bad buffer drops its oldest.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// One step of a finished episode: the global state, the joint action and the episode's return.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The episode's return.
    pub ret: f32,
    /// Global state.
    pub state: Vec<f32>,
    /// Every agent's action.
    pub actions: Vec<u32>,
}

/// The good and bad buffers with the return history that splits them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Split {
    capacity: usize,
    window: usize,
    /// Samples of superior episodes.
    pub good: Vec<Sample>,
    /// Samples of inferior episodes, oldest first.
    pub bad: VecDeque<Sample>,
    recent: VecDeque<f32>,
}

impl Split {
    /// Empty buffers of `capacity` samples each, judged against the last `window` returns.
    pub fn new(capacity: usize, window: usize) -> Self {
        Split { capacity, window, good: Vec::new(), bad: VecDeque::new(), recent: VecDeque::new() }
    }

    fn moving_mean(&self) -> Option<f32> {
        (!self.recent.is_empty()).then(|| self.recent.iter().sum::<f32>() / self.recent.len() as f32)
    }

    /// Whether an episode of return `ret` is superior.
    pub fn is_superior(&self, ret: f32) -> bool {
        let lowest = self.good.iter().map(|s| s.ret).fold(f32::INFINITY, f32::min);
        (self.good.is_empty() || ret >= lowest) && self.moving_mean().is_none_or(|m| ret > m)
    }

    /// Files one finished episode of return `ret` and steps `(state, actions)`; returns
    /// whether it was superior.
    pub fn file(&mut self, ret: f32, steps: Vec<(Vec<f32>, Vec<u32>)>) -> bool {
        let superior = self.is_superior(ret);
        self.recent.push_back(ret);
        if self.recent.len() > self.window {
            self.recent.pop_front();
        }
        let samples = steps.into_iter().map(|(state, actions)| Sample { ret, state, actions });
        if superior {
            self.good.extend(samples);
            let floor = self.moving_mean().unwrap_or(f32::NEG_INFINITY);
            self.good.retain(|s| s.ret >= floor);
            if self.good.len() > self.capacity {
                // Highest returns first; among equals the newest (stable sort keeps the order).
                self.good.reverse();
                self.good.sort_by(|a, b| b.ret.total_cmp(&a.ret));
                self.good.truncate(self.capacity);
            }
        } else {
            self.bad.extend(samples);
            while self.bad.len() > self.capacity {
                self.bad.pop_front();
            }
        }
        superior
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(len: usize, tag: f32) -> Vec<(Vec<f32>, Vec<u32>)> {
        (0..len).map(|k| (vec![tag, k as f32], vec![k as u32])).collect()
    }

    #[test]
    fn episodes_are_split_by_the_moving_floor() {
        let mut s = Split::new(5, 3);
        assert!(s.file(1.0, episode(2, 1.0)), "the first episode is superior");
        assert!(!s.file(1.0, episode(2, 2.0)), "no better than the mean (1)");
        assert!(!s.file(0.5, episode(2, 3.0)));
        assert_eq!(s.bad.len(), 4);
        // Moving mean of (1, 1, 0.5) = 0.833, the lowest good return 1: a tie with it is superior.
        assert!(s.is_superior(1.0) && !s.is_superior(0.9));
        assert!(s.file(4.0, episode(2, 4.0)));
        // Recent (1, 0.5, 4): mean 1.833 > 1, so the first episode's samples are dropped.
        assert!(s.good.iter().all(|x| x.ret == 4.0) && s.good.len() == 2, "{:?}", s.good);
        assert!(!s.is_superior(3.9) && s.is_superior(4.0));
    }

    #[test]
    fn buffers_keep_their_capacity() {
        let mut s = Split::new(3, 100);
        s.file(5.0, episode(4, 5.0));
        let steps: Vec<f32> = s.good.iter().map(|x| x.state[1]).collect();
        assert_eq!(steps, vec![3.0, 2.0, 1.0], "capacity: the newest of equal returns kept");
        for k in 0..4 {
            assert!(!s.file(-1.0, episode(1, k as f32)));
        }
        let tags: Vec<f32> = s.bad.iter().map(|x| x.state[0]).collect();
        assert_eq!(tags, vec![1.0, 2.0, 3.0], "the oldest dropped");
    }
}
