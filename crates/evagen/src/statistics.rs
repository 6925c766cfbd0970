//! Statistics over seeds and tasks for results tables: mean ± std, the interquartile mean, the
//! stratified bootstrap confidence interval and the probability of improvement of Agarwal et
//! al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice" (NeurIPS 2021;
//! the `rliable` library's definitions: IQM = the 25% trimmed mean as `scipy.stats.trim_mean`,
//! runs resampled with replacement within each task, percentile intervals, P(X > Y) per task
//! as the Mann–Whitney U statistic over m·n pairs, averaged over tasks).

use rand::{Rng, SeedableRng};

use crate::envs::EnvRng;

/// Mean and sample standard deviation (n − 1; `None` for fewer than two values, so one seed is
/// never shown as "± 0").
pub fn mean_std(xs: &[f64]) -> (f64, Option<f64>) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let std = (xs.len() > 1).then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    (mean, std)
}

/// The interquartile mean: the mean of the values left after ⌊n/4⌋ are cut from each end.
pub fn iqm(xs: &[f64]) -> f64 {
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    let kept = &sorted[cut..sorted.len() - cut];
    kept.iter().sum::<f64>() / kept.len() as f64
}

/// The `confidence` (e.g. 0.95) percentile interval of `statistic` over `reps` stratified
/// bootstrap resamples of `scores` (tasks × runs: each task's runs resampled with replacement,
/// the statistic taken over all of them), drawn from `seed`.
pub fn stratified_bootstrap_ci(
    scores: &[Vec<f64>],
    statistic: impl Fn(&[f64]) -> f64,
    reps: usize,
    confidence: f64,
    seed: u64,
) -> (f64, f64) {
    let mut rng = EnvRng::seed_from_u64(seed);
    let mut pooled = Vec::with_capacity(scores.iter().map(Vec::len).sum());
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            pooled.clear();
            for task in scores {
                pooled.extend((0..task.len()).map(|_| task[rng.random_range(0..task.len())]));
            }
            statistic(&pooled)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let at = |q: f64| stats[((q * (reps - 1) as f64).round() as usize).min(reps - 1)];
    let tail = (1.0 - confidence) / 2.0;
    (at(tail), at(1.0 - tail))
}

/// P(X > Y): per task, the share of (x, y) run pairs with x > y (ties count ½), averaged over
/// the tasks both have runs on (`None` if there is none).
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> Option<f64> {
    let per_task: Vec<f64> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
        .map(|(a, b)| {
            let wins: f64 = a
                .iter()
                .flat_map(|p| {
                    b.iter().map(move |q| {
                        if p > q {
                            1.0
                        } else if p == q {
                            0.5
                        } else {
                            0.0
                        }
                    })
                })
                .sum();
            wins / (a.len() * b.len()) as f64
        })
        .collect();
    (!per_task.is_empty()).then(|| per_task.iter().sum::<f64>() / per_task.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std_by_hand() {
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        // Σ(x − 5)² = 32, / 7.
        assert!((s.unwrap() - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_std(&[3.0]), (3.0, None));
    }

    #[test]
    fn iqm_trims_a_quarter_from_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]), 4.5, "(3 + 4 + 5 + 6) / 4");
        assert_eq!(iqm(&[5.0, 1.0, 9.0]), 5.0, "⌊3/4⌋ = 0 cut: the mean");
        assert_eq!(iqm(&[0.0, 10.0, 1.0, 2.0, 3.0]), 2.0, "one cut from each end of 5");
    }

    #[test]
    fn probability_of_improvement_by_hand() {
        let x = vec![vec![1.0, 3.0], vec![5.0]];
        let y = vec![vec![2.0, 3.0], vec![4.0, 6.0]];
        // Task 1: pairs (1,2) 0, (1,3) 0, (3,2) 1, (3,3) ½ → 1.5/4; task 2: (5,4) 1, (5,6) 0 → ½.
        let p = probability_of_improvement(&x, &y).unwrap();
        assert!((p - (0.375 + 0.5) / 2.0).abs() < 1e-12, "{p}");
        assert_eq!(probability_of_improvement(&[vec![]], &[vec![1.0]]), None);
    }

    /// On normal data (10 tasks × 5 runs, σ = 1) the 95% interval of the mean covers the true
    /// mean about 95% of the time: 1000 datasets, coverage within 0.90–0.99.
    #[test]
    fn bootstrap_interval_covers_the_mean_at_its_level() {
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = EnvRng::seed_from_u64(11);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let trials = 1000;
        let covered = (0..trials)
            .filter(|k| {
                let scores: Vec<Vec<f64>> = (0..10)
                    .map(|t| {
                        (0..5)
                            .map(|_| {
                                t as f64 + {
                                    let e: f64 = StandardNormal.sample(&mut rng);
                                    e
                                }
                            })
                            .collect()
                    })
                    .collect();
                let (lo, hi) = stratified_bootstrap_ci(&scores, mean, 400, 0.95, *k as u64);
                (lo..=hi).contains(&4.5)
            })
            .count();
        let share = covered as f64 / trials as f64;
        assert!((0.90..=0.99).contains(&share), "coverage {share}");
    }
}
