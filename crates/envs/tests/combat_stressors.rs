//! The paper's Table 2 stressors: occlusion drops visible rows at rate σ, independently;
//! noise has std D on the continuous features only; neither changes the battle; decoys look
//! like enemies, never fight, never decide the battle, and pay a bounded low-value reward.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{
    ATTACK_0, CombatConfig, CombatOptions, Layout, METRICS, MOVE_NORTH, MapId, STOP, Script, Team,
};
use evagen_envs::env_rng;

/// Every observation row's range: enemy rows, then ally rows.
fn rows(l: &Layout) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    (0..l.n_enemy_slots).map(|j| l.enemy_row(j)).chain((0..l.n_agents - 1).map(|k| l.ally_row(k)))
}

/// Plays `episodes` scripted episodes of `stressed` next to its clean twin with the same seeds
/// and actions, checks that the battles stay identical, and hands every agent's pair of
/// observations (clean, stressed) to `compare`. Seeds start at `1000 × map index` so that
/// different maps draw independent stressor streams.
fn lockstep(stressed: CombatConfig, episodes: u64, mut compare: impl FnMut(&Layout, &[f32], &[f32])) {
    let clean_config = CombatConfig {
        occlusion: 0.0,
        noise: 0.0,
        options: CombatOptions { script: Script::FocusFire, ..CombatOptions::default() },
        ..stressed
    };
    let (mut clean, mut noisy) = (Runner::new(clean_config), Runner::new(stressed));
    let mut rng = env_rng(4, 4);
    let first = 1000 * stressed.map as u64;
    for seed in first..first + episodes {
        clean.reset(seed);
        noisy.reset(seed);
        loop {
            assert_eq!(clean.env.units(), noisy.env.units(), "stressors changed the battle");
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
fn occlusion_drops_visible_rows_independently_at_rate_sigma() {
    let cases = [
        (MapId::EightMarines, 0.1, 40),
        (MapId::ThreeMarines, 0.3, 150),
        (MapId::TwoMarinesVsZealot, 0.3, 150),
    ];
    for (map, sigma, episodes) in cases {
        let config = CombatConfig { occlusion: sigma, ..CombatConfig::clean(map) };
        let (mut trials, mut dropped, mut pairs, mut both) = (0, 0, 0, 0);
        lockstep(config, episodes, |l, clean, occluded| {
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
            let (move_c, move_o) = (&clean[..4], &occluded[..4]);
            assert_eq!(move_c, move_o);
            assert_eq!(clean[l.own()], occluded[l.own()]);
        });
        let p = f64::from(sigma);
        let (z, z2) = (z_score(dropped, trials, p), z_score(both, pairs, p * p));
        println!(
            "occlusion {map:?} σ={sigma}: dropped {dropped}/{trials} = {:.4} (z = {z:.2}); adjacent pairs {both}/{pairs} (z = {z2:.2})",
            dropped as f64 / trials as f64
        );
        assert!(trials > 5000 && z.abs() < 4.0 && z2.abs() < 4.0);
    }
}

#[test]
fn noise_has_std_d_on_continuous_features_only() {
    let d = 0.1_f32;
    for preset in ["NOI-L", "DPD"] {
        let config = CombatConfig::preset(MapId::ThreeMarines, preset).unwrap();
        assert_eq!(config.noise, d);
        let (mut n, mut sum, mut sum_sq) = (0usize, 0.0f64, 0.0f64);
        lockstep(config, 30, |l, clean, noisy| {
            assert_eq!(clean[..4], noisy[..4], "move flags are binary");
            for r in rows(l) {
                let (c, o) = (&clean[r.clone()], &noisy[r]);
                if c.iter().all(|&x| x == 0.0) || o.iter().all(|&x| x == 0.0) {
                    continue; // hidden, or dropped by DPD's occlusion
                }
                assert_eq!(c[0], o[0], "flags are binary");
                // dist, health ∈ [0, 1]; dx, dy ∈ [−1, 1].
                for (k, (&cv, &ov)) in c.iter().zip(o).enumerate().skip(1) {
                    let lo = if k == 2 || k == 3 { -1.0 } else { 0.0 };
                    assert!((lo..=1.0).contains(&ov), "feature {k} = {ov} out of range");
                    if cv - 4.0 * d > lo && cv + 4.0 * d < 1.0 {
                        let e = f64::from(ov - cv);
                        (n, sum, sum_sq) = (n + 1, sum + e, sum_sq + e * e);
                    }
                }
            }
            let own = noisy[l.own()][0];
            assert!((0.0..=1.0).contains(&own));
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
    for map in MapId::ALL {
        let mut run = Runner::new(CombatConfig::preset(map, "DEC-L").unwrap());
        let mut real_slots = std::collections::BTreeSet::new();
        for seed in 0..20 {
            run.reset(seed);
            let l = *run.env.layout();
            let units = run.env.units();
            assert_eq!(units.iter().filter(|u| u.team == Team::Decoy).count(), 10);
            for (j, &u) in run.env.slots().iter().enumerate() {
                let unit = &units[usize::from(u)];
                let flag = run.state[l.state_enemy_row(j).end - 1];
                assert_eq!(flag, f32::from(unit.team == Team::Decoy), "state decoy flag of slot {j}");
                assert_eq!((unit.kind, unit.hp), (map.scenario().enemy, map.scenario().enemy.stats().hp));
                if unit.team == Team::Enemy {
                    real_slots.insert(j);
                }
                // Seen rows have the same form for decoys and enemies: full health (and shield).
                for i in 0..l.n_agents {
                    let row = &run.obs_of(i)[l.enemy_row(j)];
                    if row.iter().any(|&x| x != 0.0) {
                        assert!(row[4..].iter().all(|&x| x == 1.0), "{row:?}");
                    }
                }
            }
        }
        assert!(
            real_slots.len() > map.scenario().n_enemies,
            "{map:?}: enemy slots never move: {real_slots:?}"
        );
    }
}

#[test]
fn decoys_never_fight_nor_decide_the_battle() {
    let mut rng = env_rng(8, 8);
    for map in MapId::ALL {
        let mut run = Runner::new(CombatConfig::preset(map, "DEC-L").unwrap());
        let n = map.scenario().n_allies;
        let mut wins = 0;
        for seed in 0..20 {
            run.reset(seed);
            loop {
                run.scripted(&mut rng);
                let out = run.step();
                for u in run.env.units() {
                    match u.team {
                        Team::Decoy => assert!(u.fired_at.is_none() && u.target.is_none(), "{u:?}"),
                        Team::Enemy => assert!(u.target.is_none_or(|t| usize::from(t) < n), "{u:?}"),
                        Team::Ally => {}
                    }
                }
                let alive = |t: Team| run.env.units().iter().filter(|u| u.team == t && u.alive()).count();
                let (allies, enemies, decoys) = (alive(Team::Ally), alive(Team::Enemy), alive(Team::Decoy));
                assert_eq!(
                    out.terminated,
                    allies == 0 || enemies == 0,
                    "decoys must not keep a battle going"
                );
                if let Some(m) = out.metrics {
                    assert_eq!(m.success, enemies == 0 && allies > 0);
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
        println!("decoys {map:?}: focus fire wins {wins}/20 with decoys on the field");
        assert!(wins > 0, "{map:?}");
    }
}

#[test]
fn shooting_decoys_pays_a_bounded_low_value_reward() {
    // Agents that hunt decoys only: nearest attackable decoy, else walk to the nearest decoy.
    let mut run = Runner::new(CombatConfig::preset(MapId::EightMarines, "DEC-L").unwrap());
    let rate = run.env.decoy_rate();
    // Ten marines of 45 hp pay 10 % of the win reward in total.
    assert!((rate * 10.0 * 45.0 - 0.1 * 200.0).abs() < 1e-4, "{rate}");
    let na = run.n_actions();
    let (mut paid, mut most_killed) = (0.0f32, 0.0f32);
    for seed in 0..10 {
        run.reset(seed);
        let mut returned = 0.0;
        loop {
            let units = run.env.units();
            for (i, a) in run.actions.iter_mut().enumerate() {
                let me = &units[i];
                let decoys = run.env.slots().iter().enumerate().filter(|&(_, &u)| {
                    let d = &units[usize::from(u)];
                    d.team == Team::Decoy && d.alive()
                });
                let nearest = decoys.min_by(|x, y| {
                    let dist = |s: &u8| me.pos.dist(units[usize::from(*s)].pos);
                    dist(x.1).total_cmp(&dist(y.1))
                });
                *a = match nearest {
                    _ if !me.alive() => 0,
                    Some((j, _)) if run.avail[i * na + ATTACK_0 + j] => ATTACK_0 + j,
                    Some((_, &u)) => {
                        let to = units[usize::from(u)].pos - me.pos;
                        let dirs = [to.y > 0.0, to.y < 0.0, to.x > 0.0, to.x < 0.0];
                        let big = if to.x.abs() > to.y.abs() { [2, 3] } else { [0, 1] };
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
