//! The paper's Table 2 stressors on SMAClite: with every stressor off each preset of every map
//! is SMAClite; occlusion drops seen rows at rate σ, independently; noise has std D on the
//! continuous features only; neither changes the battle; decoys look like enemies, never fight,
//! never decide the battle, and pay a bounded low-value reward.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{
    ATTACK_0, CombatConfig, CombatOptions, EnemyAi, Layout, METRICS, MOVE_NORTH, MapInfo, STOP, Script,
    presets,
};
use evagen_envs::env_rng;

/// Every observation row's range: enemy rows, then ally rows.
fn rows(l: &Layout) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    (0..l.n_rows()).map(|k| l.row(k))
}

fn map(name: &str) -> MapInfo {
    MapInfo::built_in(name).unwrap()
}

#[test]
fn every_preset_of_every_map_with_its_stressors_off_is_smaclite() {
    // SMAClite's rules (attack-move everywhere) and dense reward: the same observations, state,
    // masks, rewards and ends, step for step, under random play.
    for name in MapInfo::built_in_names() {
        let smaclite = CombatConfig::smaclite(map(name));
        for preset in presets() {
            let config = CombatConfig::preset(map(name), preset).unwrap().without_stressors();
            let config = CombatConfig {
                options: CombatOptions { enemy_ai: EnemyAi::AttackMove, ..config.options },
                ..config
            };
            let (mut a, mut b) = (Runner::new(smaclite.clone()), Runner::new(config));
            let mut rng = env_rng(11, 0);
            for seed in 0..2 {
                a.reset(seed);
                b.reset(seed);
                for t in 0..40 {
                    assert_eq!(
                        (&a.obs, &a.state, &a.avail),
                        (&b.obs, &b.state, &b.avail),
                        "{name}/{preset} step {t}"
                    );
                    a.random(&mut rng);
                    b.actions.copy_from_slice(&a.actions);
                    let (x, y) = (a.step(), b.step());
                    assert_eq!(
                        (x.reward, x.terminated, x.truncated),
                        (y.reward, y.terminated, y.truncated),
                        "{name}/{preset}"
                    );
                    if x.done() {
                        break;
                    }
                }
            }
        }
    }
}

/// Plays `episodes` scripted episodes of `stressed` next to its clean twin with the same seeds
/// and actions, checks that the battles stay identical, and hands every agent's pair of
/// observations (clean, stressed) to `compare`. Seeds start at `first`.
fn lockstep(
    stressed: CombatConfig,
    first: u64,
    episodes: u64,
    mut compare: impl FnMut(&Layout, &[f32], &[f32]),
) {
    let options = CombatOptions { script: Script::FocusFire, ..CombatOptions::default() };
    let clean_config = CombatConfig { occlusion: 0.0, noise: 0.0, options, ..stressed.clone() };
    let (mut clean, mut noisy) =
        (Runner::new(clean_config), Runner::new(CombatConfig { options, ..stressed }));
    let mut rng = env_rng(4, 4);
    for seed in first..first + episodes {
        clean.reset(seed);
        noisy.reset(seed);
        loop {
            assert_eq!(clean.env.world().units, noisy.env.world().units, "stressors changed the battle");
            assert_eq!(clean.state, noisy.state, "stressors reached the state");
            assert_eq!(clean.avail, noisy.avail, "stressors reached the masks");
            let l = *clean.env.layout();
            for i in 0..l.n_agents {
                compare(&l, clean.obs_of(i), noisy.obs_of(i));
            }
            clean.scripted(&mut rng);
            noisy.actions.copy_from_slice(&clean.actions);
            let (a, b) = (clean.step(), noisy.step());
            assert_eq!((a.reward, a.terminated, a.truncated), (b.reward, b.terminated, b.truncated));
            if a.done() {
                break;
            }
        }
    }
}

/// |z| of `k` successes in `n` Bernoulli(p) trials.
fn z_score(k: usize, n: usize, p: f64) -> f64 {
    (k as f64 - n as f64 * p) / (n as f64 * p * (1.0 - p)).sqrt()
}

#[test]
fn occlusion_drops_seen_rows_independently_at_rate_sigma() {
    for (k, (name, sigma, episodes)) in
        [("8m", 0.1, 40), ("3m", 0.3, 150), ("2s3z", 0.3, 30)].into_iter().enumerate()
    {
        let config = CombatConfig { occlusion: sigma, ..CombatConfig::preset(map(name), "CBC").unwrap() };
        let (mut trials, mut dropped, mut pairs, mut both) = (0, 0, 0, 0);
        lockstep(config, 1000 * k as u64, episodes, |l, clean, occluded| {
            let mut drops = Vec::new();
            for r in rows(l) {
                let (c, o) = (&clean[r.clone()], &occluded[r]);
                if c.iter().all(|&x| x == 0.0) {
                    assert!(o.iter().all(|&x| x == 0.0), "occlusion revealed a hidden row");
                    continue;
                }
                let gone = o.iter().all(|&x| x == 0.0);
                assert!(gone || c == o, "a kept row changed: {c:?} vs {o:?}");
                drops.push(gone);
            }
            trials += drops.len();
            dropped += drops.iter().filter(|&&d| d).count();
            for w in drops.windows(2) {
                pairs += 1;
                both += usize::from(w[0] && w[1]);
            }
            assert_eq!(clean[..4], occluded[..4]);
            assert_eq!(clean[l.own()], occluded[l.own()]);
        });
        let p = f64::from(sigma);
        let (z, z2) = (z_score(dropped, trials, p), z_score(both, pairs, p * p));
        println!(
            "occlusion {name} σ={sigma}: dropped {dropped}/{trials} (z = {z:.2}); adjacent pairs {both}/{pairs} (z = {z2:.2})"
        );
        assert!(trials > 5000 && z.abs() < 4.0 && z2.abs() < 4.0, "{name}");
    }
}

#[test]
fn noise_has_std_d_on_continuous_features_only() {
    let d = 0.1_f32;
    for (k, preset) in ["NOI-L", "DPD"].into_iter().enumerate() {
        let config = CombatConfig::preset(map("2s3z"), preset).unwrap();
        assert_eq!(config.noise, d);
        let (mut n, mut sum, mut sum_sq) = (0usize, 0.0f64, 0.0f64);
        lockstep(config, 100 * k as u64, 12, |l, clean, noisy| {
            assert_eq!(clean[..4], noisy[..4], "move flags are binary");
            for (r, range) in rows(l).enumerate() {
                let (c, o) = (&clean[range.clone()], &noisy[range]);
                if c.iter().all(|&x| x == 0.0) || o.iter().all(|&x| x == 0.0) {
                    continue; // not seen, or dropped by DPD's occlusion
                }
                let n_cont =
                    5 + usize::from(if r < l.n_enemy_slots { l.enemy_shield } else { l.ally_shield });
                assert_eq!(c[0], o[0], "flags are binary");
                assert_eq!(c[n_cont..], o[n_cont..], "unit-type one-hots are binary");
                // dist, health, shield ∈ [0, 1]; dx, dy ∈ [−1, 1].
                for (k, (&cv, &ov)) in c.iter().zip(o).enumerate().take(n_cont).skip(1) {
                    let lo = if k == 2 || k == 3 { -1.0 } else { 0.0 };
                    assert!((lo..=1.0).contains(&ov), "feature {k} = {ov} out of range");
                    if cv - 4.0 * d > lo && cv + 4.0 * d < 1.0 {
                        let e = f64::from(ov - cv);
                        (n, sum, sum_sq) = (n + 1, sum + e, sum_sq + e * e);
                    }
                }
            }
            let (own, n_own) = (l.own(), 1 + usize::from(l.ally_shield));
            assert_eq!(
                clean[own.start + n_own..own.end],
                noisy[own.start + n_own..own.end],
                "own unit-type one-hot"
            );
            assert!(noisy[own.start..own.start + n_own].iter().all(|x| (0.0..=1.0).contains(x)));
        });
        let mean = sum / n as f64;
        let std = (sum_sq / n as f64 - mean * mean).sqrt();
        println!("noise {preset}: {n} unclipped samples, mean {mean:+.5}, std {std:.5} (D = {d})");
        assert!(n > 5000, "{n}");
        let d = f64::from(d);
        assert!(mean.abs() < 4.0 * d / (n as f64).sqrt(), "{mean}");
        assert!((std / d - 1.0).abs() < 0.05, "{std}");
    }
}

#[test]
fn decoys_look_like_enemies_and_only_the_state_marks_them() {
    for name in ["2m_vs_1z", "3m", "8m", "2s3z"] {
        let mut run = Runner::preset(name, "DEC-L");
        let mut real_slots = std::collections::BTreeSet::new();
        for seed in 0..20 {
            run.reset(seed);
            let l = *run.env.layout();
            let w = run.env.world();
            assert_eq!(w.units.iter().filter(|u| u.decoy).count(), 10);
            for (j, &u) in w.slot_units.iter().enumerate() {
                let u = usize::from(u);
                let unit = &w.units[u];
                let flag = run.state[l.state_enemy_row(j).end - 1];
                assert_eq!(flag, f32::from(u8::from(unit.decoy)), "state decoy flag of slot {j}");
                assert!(!unit.is_agent() && unit.hp == w.ty(u).hp);
                if !unit.decoy {
                    real_slots.insert(j);
                }
                // Seen rows have the same form for decoys and enemies: full health (and shield).
                for i in 0..l.n_agents {
                    let row = &run.obs_of(i)[l.enemy_row(j)];
                    if row.iter().any(|&x| x != 0.0) {
                        let shield = usize::from(l.enemy_shield);
                        assert!(row[4..5 + shield].iter().all(|&x| x == 1.0), "{row:?}");
                    }
                }
            }
        }
        assert!(
            real_slots.len() > run.env.world().n_enemies,
            "{name}: enemy slots never move: {real_slots:?}"
        );
    }
}

#[test]
fn decoys_never_fight_nor_decide_the_battle() {
    let mut rng = env_rng(8, 8);
    for name in ["3m", "8m", "2m_vs_1z"] {
        let mut run = Runner::preset(name, "DEC-L");
        let mut wins = 0;
        for seed in 0..20 {
            run.reset(seed);
            loop {
                run.scripted(&mut rng);
                let out = run.step();
                let w = run.env.world();
                for u in &w.units {
                    if u.decoy {
                        assert!(u.fired_at.is_none() && u.target.is_none(), "{u:?}");
                    } else if !u.is_agent() {
                        assert!(u.target.is_none_or(|t| w.units[usize::from(t)].is_agent()), "{u:?}");
                    }
                }
                let (allies, enemies, decoys) = (w.agents_alive(), w.enemies_alive(), w.decoys_alive());
                assert_eq!(
                    out.terminated,
                    allies == 0 || enemies == 0,
                    "decoys must not keep a battle going"
                );
                if let Some(m) = out.metrics {
                    assert_eq!(m.success, enemies == 0);
                    // The scripted policy ignores decoys, so every win leaves all ten standing.
                    if m.success {
                        wins += 1;
                        assert_eq!(decoys, 10);
                        assert_eq!(m.episode_return, 200.0);
                    }
                    break;
                }
            }
        }
        println!("decoys {name}: focus fire wins {wins}/20 with decoys on the field");
        assert!(wins > 0, "{name}");
    }
}

#[test]
fn shooting_decoys_pays_a_bounded_low_value_reward() {
    // Agents that hunt decoys only: nearest attackable decoy, else walk to the nearest decoy.
    let mut run = Runner::preset("8m", "DEC-L");
    let rate = run.env.decoy_rate();
    // Ten marines of 45 hp pay 10 % of the win reward in total.
    assert!((rate * 10.0 * 45.0 - 0.1 * 200.0).abs() < 1e-4, "{rate}");
    let na = run.n_actions();
    let (mut paid, mut most_killed) = (0.0f32, 0.0f32);
    for seed in 0..10 {
        run.reset(seed);
        let mut returned = 0.0;
        loop {
            let w = run.env.world();
            for (i, a) in run.actions.iter_mut().enumerate() {
                let me = &w.units[w.agent(i)];
                let dist = |u: usize| {
                    let p = w.units[u].pos;
                    (p[0] - me.pos[0]).hypot(p[1] - me.pos[1])
                };
                let nearest = w
                    .slot_units
                    .iter()
                    .enumerate()
                    .filter(|&(_, &u)| w.units[usize::from(u)].decoy && w.units[usize::from(u)].alive)
                    .min_by(|x, y| dist(usize::from(*x.1)).total_cmp(&dist(usize::from(*y.1))));
                *a = match nearest {
                    _ if !me.alive => 0,
                    Some((j, _)) if run.avail[i * na + ATTACK_0 + j] => ATTACK_0 + j,
                    Some((_, &u)) => {
                        let p = w.units[usize::from(u)].pos;
                        let to = [p[0] - me.pos[0], p[1] - me.pos[1]];
                        let dirs = [to[1] > 0.0, to[1] < 0.0, to[0] > 0.0, to[0] < 0.0];
                        let big = if to[0].abs() > to[1].abs() { [2, 3] } else { [0, 1] };
                        big.into_iter()
                            .find(|&d| dirs[d] && run.avail[i * na + MOVE_NORTH + d])
                            .map_or(STOP, |d| MOVE_NORTH + d)
                    }
                    None => STOP,
                };
            }
            let out = run.step();
            returned += out.reward;
            if let Some(m) = out.metrics {
                assert!(!m.success, "decoys never win a battle");
                let decoy_return = m.extra[METRICS.iter().position(|&n| n == "decoy_return").unwrap()];
                let killed = m.extra[METRICS.iter().position(|&n| n == "decoys_killed").unwrap()];
                assert!((decoy_return - returned).abs() < 1e-3 && m.episode_return == returned);
                assert!(decoy_return <= 0.1 * 200.0 + 1e-3, "{decoy_return}");
                assert!(decoy_return >= killed * 45.0 * rate - 1e-3);
                paid = paid.max(decoy_return);
                most_killed = most_killed.max(killed);
                break;
            }
        }
    }
    println!("decoy hunters: best episode killed {most_killed} decoys for {paid:.3} (a win pays 200)");
    assert!(most_killed >= 3.0 && paid > 0.0);
}
