//! EVA-Gen wired into the trainer: the bit budget is a config error naming the numbers, ρ ≡ 1
//! without RSR (and not otherwise), an EVA-Gen run resumes exactly, `train.csv` carries the
//! EVA-Gen means, and the belief improves with training.

mod common;

use evagen::{Config, Trainer};

fn config(algo: &str, extra: &[&str]) -> Config {
    let mut sets: Vec<String> =
        [format!("algo={algo}"), "steps=80".into(), "n_envs=4".into(), "rollout_len=10".into()].into();
    sets.extend(
        ["ppo.epochs=1", "eva.latent_dim=8", "eva.aux_batch=32", "eva.aux_updates=2"].map(String::from),
    );
    sets.extend(extra.iter().map(|s| s.to_string()));
    Config::resolve(&[], &sets).expect("valid config")
}

#[test]
fn messages_over_the_bit_budget_are_a_config_error() {
    let c = config("eva-gen", &["eva.msg_dim=8", "eva.msg_bits=8", "eva.bandwidth_bits=100"]);
    let err = Trainer::new(c, common::corridor(false)).err().expect("over budget").to_string();
    for part in ["eva.bandwidth_bits", "2 agents", "8 dims", "8 bits", "128", "100"] {
        assert!(err.contains(part), "{part} missing from: {err}");
    }
    let c = config("eva-gen", &["eva.msg_dim=8", "eva.msg_bits=8", "eva.bandwidth_bits=128"]);
    assert!(Trainer::new(c, common::corridor(false)).is_ok());
    // msg_bits = 0 takes what B leaves: 64 bits for 2 agents × 8 dims are 4 bits each, 8 bits
    // not even one.
    assert_eq!(config("eva-gen", &["eva.bandwidth_bits=64"]).eva.bits_per_dim(2), 4);
    let c = config("eva-gen", &["eva.msg_dim=8", "eva.bandwidth_bits=8"]);
    let err = Trainer::new(c, common::corridor(false)).err().expect("no bit per dim").to_string();
    assert!(err.contains("eva.bandwidth_bits") && err.contains("less than one bit"), "{err}");
}

#[test]
fn rho_is_one_without_rsr_and_varies_with_it() {
    let weights = |algo: &str| {
        let mut t = Trainer::new(config(algo, &[]), common::corridor(false)).unwrap();
        let stats = t.iterate().unwrap();
        let eva = stats.eva.expect("EVA-Gen stats");
        assert!(eva.g >= 0.0 && eva.diffusion_loss > 0.0 && eva.belief_error > 0.0, "{eva:?}");
        t.sample_weights().to_vec()
    };
    let full = weights("eva-gen");
    assert!(full.iter().any(|&r| (r - 1.0).abs() > 1e-3), "ρ of the full method is not constant");
    assert!(weights("eva-gen-wo-rsr").iter().all(|&r| r == 1.0));
}

fn run_options() -> evagen::run::RunOptions {
    evagen::run::RunOptions {
        command: "test".into(),
        stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    }
}

/// Kill an EVA-Gen run after its first checkpoint and resume it: the logs must be exactly
/// those of the uninterrupted run (denoiser, messenger, EMA target, their optimizers, the
/// replay, the running moments, the uniform twin and the learner's stream all come back).
#[test]
fn eva_gen_runs_resume_exactly_from_a_checkpoint() {
    use evagen::run::{self, Silent};
    let opts = run_options();
    let read = |p: std::path::PathBuf| std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
    let cases = [
        ("eva-gen", "eva.compare_uniform=true"),
        ("eva-gen", "eva.acting_ema=0.1"),
        ("eva-gen-wo-cib", "eva.belief=mean"),
    ];
    for (algo, extra) in cases {
        let mut c = config(
            algo,
            &[
                "steps=160",
                "eval_interval=40",
                "eval_episodes=2",
                "checkpoint_interval=80",
                "eva.drop_prob=0.3",
                extra,
            ],
        );
        c.env = "pass/CRB".into();
        let root =
            std::env::temp_dir().join(format!("evagen-eva-resume-{}-{algo}-{extra}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let whole = run::train(c.clone(), &root.join("a"), &opts, &mut Silent).unwrap();
        let killed = run::train(c, &root.join("b"), &opts, &mut Silent).unwrap();
        std::fs::remove_file(killed.dir.join("checkpoints/step000000000160.ckpt")).unwrap();
        std::fs::remove_file(killed.dir.join("summary.json")).unwrap();
        run::resume(&killed.dir, None, &opts, &mut Silent).unwrap();
        for f in ["train.csv", "eval.csv"] {
            assert_eq!(read(whole.dir.join(f)), read(killed.dir.join(f)), "{algo}: {f} differs after resume");
        }
        std::fs::remove_dir_all(&root).unwrap();
    }
}

#[test]
fn train_csv_logs_the_eva_means_every_iteration() {
    use evagen::run::{self, Silent};
    let mut c = config("eva-gen", &["eval_interval=40", "eval_episodes=2", "checkpoint_interval=40"]);
    c.env = "pass/CRB".into();
    let dir = std::env::temp_dir().join(format!("evagen-eva-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = run::train(c, &dir, &run_options(), &mut Silent).unwrap();
    let text = std::fs::read_to_string(out.dir.join("train.csv")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{text}");
    // Each column with the range its value must lie in.
    for (name, lo, hi) in [
        ("eva/g", 0.0, f32::INFINITY),
        ("eva/w", 1e-3, 10.0),
        ("eva/rho_raw", 0.0, 10.0),
        ("eva/rho_min", 0.0, 1.0),
        ("eva/rho_small", 0.0, 1.0),
        ("eva/rho_tiny", 0.0, 1.0),
        ("eva/ess", 1e-6, 1.0 + 1e-6),
        ("eva/sigma", 0.0, f32::INFINITY),
        ("eva/kl", 0.0, f32::INFINITY),
        ("eva/diffusion_loss", 1e-6, f32::INFINITY),
        ("eva/belief_error", 1e-6, f32::INFINITY),
        ("eva/belief_error_top10", 1e-6, f32::INFINITY),
    ] {
        let k = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} in {header:?}"));
        for row in &rows {
            let v: f32 = row[k].parse().unwrap_or_else(|e| panic!("{name} = {:?}: {e}", row[k]));
            assert!(v >= lo && v <= hi && v.is_finite(), "{name} = {v} outside [{lo}, {hi}]");
        }
    }
}

/// Backward Flow learns: on the corridor the belief error ‖ẑ − z‖ and the diffusion loss fall
/// over 30 iterations (measured: 8.3 → 3.7 and 0.58 → 0.27 at seed 0).
#[test]
fn the_belief_error_and_the_diffusion_loss_fall_with_training() {
    let c = Config::resolve(
        &[],
        &["algo=eva-gen", "n_envs=16", "rollout_len=20", "ppo.epochs=4", "ppo.lr=2e-3", "steps=24000"]
            .map(String::from),
    )
    .unwrap();
    let mut t = Trainer::new(c, common::corridor(false)).unwrap();
    let stats: Vec<_> = (0..30).map(|_| t.iterate().unwrap().eva.unwrap()).collect();
    let (first, last) = (stats[0], stats[29]);
    assert!(last.belief_error < 0.75 * first.belief_error, "{first:?} → {last:?}");
    assert!(last.diffusion_loss < 0.75 * first.diffusion_loss, "{first:?} → {last:?}");
}

#[test]
fn every_eva_recipe_and_cib_target_trains_with_finite_stats() {
    let cases: [(&str, &[&str]); 6] = [
        ("eva-gen-wo-bf", &[]),
        ("eva-gen-wo-cib", &[]),
        ("eva-gen", &["eva.cib_target=advantage", "eva.drop_prob=0.5", "eva.noise_std=0.1"]),
        ("eva-gen", &["eva.cib_target=critical", "eva.actor_input=belief"]),
        ("eva-gen", &["eva.belief_samples=4", "eva.ddim_steps=1"]),
        ("eva-gen-wo-rsr", &["ppo.minibatches=2"]),
    ];
    for (algo, extra) in cases {
        let mut t = Trainer::new(config(algo, extra), common::corridor(false)).unwrap();
        for _ in 0..2 {
            let e = t.iterate().unwrap().eva.expect("EVA-Gen stats");
            let non_negative = [e.g, e.rho_raw, e.rho_min, e.sigma, e.kl, e.diffusion_loss];
            assert!(non_negative.iter().all(|v| v.is_finite() && *v >= 0.0), "{algo} {extra:?}: {e:?}");
            assert!(e.w > 0.0 && (0.0..=1.0).contains(&e.rho_small), "{algo} {extra:?}: {e:?}");
            assert!(e.belief_error > 0.0 && e.belief_error_top > 0.0, "{algo} {extra:?}: {e:?}");
            if algo == "eva-gen-wo-rsr" {
                assert_eq!((e.rho_raw, e.rho_min, e.rho_small), (1.0, 1.0, 0.0), "{algo}: ρ ≡ 1");
            }
        }
        assert!(t.evaluate(2).unwrap().success_rate.is_finite());
    }
}

/// The twin is a measurement: a run with it logs the same training and evaluation as one without
/// it, plus its held-out columns (which a run without it leaves empty).
#[test]
fn the_uniform_twin_changes_nothing_but_its_own_columns() {
    use evagen::run::{self, Silent};
    let root = std::env::temp_dir().join(format!("evagen-eva-twin-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let logs = |twin: bool, dir: &str| {
        let mut c = config("eva-gen", &["steps=120", "eval_interval=40", "eval_episodes=2"]);
        c.eva.compare_uniform = twin;
        let out = run::train(c, &root.join(dir), &run_options(), &mut Silent).unwrap();
        let read = |f: &str| std::fs::read_to_string(out.dir.join(f)).unwrap();
        (read("train.csv"), read("eval.csv"))
    };
    let ((with_train, with_eval), (without_train, without_eval)) = (logs(true, "a"), logs(false, "b"));
    std::fs::remove_dir_all(&root).unwrap();
    assert_eq!(with_eval, without_eval);
    let header: Vec<&str> = with_train.lines().next().unwrap().split(',').collect();
    let twin_columns: Vec<usize> =
        (0..header.len()).filter(|&k| header[k].starts_with("eva/heldout_error")).collect();
    assert_eq!(twin_columns.len(), 4, "{header:?}");
    for (a, b) in with_train.lines().zip(without_train.lines()).skip(1) {
        let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
        for k in 0..header.len() {
            if twin_columns.contains(&k) {
                let v: f32 = a[k].parse().unwrap_or_else(|e| panic!("{} = {:?}: {e}", header[k], a[k]));
                assert!(v.is_finite() && v > 0.0 && b[k].is_empty(), "{}: {} vs {:?}", header[k], v, b[k]);
            } else {
                assert_eq!(a[k], b[k], "{} differs with the twin", header[k]);
            }
        }
    }
}

/// `evagen eval --set` and `--checkpoint`: keys of how a trained run perceives may change, a
/// key that shapes its networks may not (the error names it); any checkpoint can be chosen by
/// its step.
#[test]
fn evaluation_takes_eval_time_keys_and_refuses_the_others() {
    use evagen::run::{self, Silent};
    let dir = std::env::temp_dir().join(format!("evagen-eva-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let c = config("eva-gen", &["eval_interval=40", "eval_episodes=2"]);
    let out = run::train(c, &dir, &run_options(), &mut Silent).unwrap();
    let opts = |keys: &[&str], checkpoint: Option<u64>| run::EvalOptions {
        episodes: Some(2),
        overrides: keys.iter().map(|k| k.to_string()).collect(),
        checkpoint,
        ..Default::default()
    };
    let keys = ["eva.ddim_steps=1", "eva.belief=mean", "eva.drop_prob=0.5", "eva.bandwidth_bits=16"];
    let (steps, _, e) = run::evaluate(&out.dir, &opts(&keys, None)).unwrap();
    assert_eq!((steps, e.episodes), (80, 2));
    let err = run::evaluate(&out.dir, &opts(&["eva.latent_dim=4"], None)).unwrap_err().to_string();
    assert!(err.contains("eva.latent_dim") && err.contains("cannot change at evaluation"), "{err}");
    // An earlier checkpoint by its step; a step without one names those there are.
    assert_eq!(run::evaluate(&out.dir, &opts(&[], Some(0))).unwrap().0, 0);
    let err = run::evaluate(&out.dir, &opts(&[], Some(40))).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(err.contains("no checkpoint at that step") && err.contains("0, 80"), "{err}");
}

/// Acting through an EMA copy of the denoiser: at rate 1 the copy is the trained denoiser, so
/// the run is the one without a copy, byte for byte; at a smaller rate the agents act on other
/// beliefs.
#[test]
fn an_acting_ema_of_rate_one_is_the_trained_denoiser() {
    use evagen::run::{self, Silent};
    let root = std::env::temp_dir().join(format!("evagen-eva-acting-ema-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let train_csv = |rate: &str| {
        let c = config(
            "eva-gen",
            &["steps=160", "eval_interval=80", "eval_episodes=2", &format!("eva.acting_ema={rate}")],
        );
        let out = run::train(c, &root.join(rate), &run_options(), &mut Silent).unwrap();
        std::fs::read_to_string(out.dir.join("train.csv")).unwrap()
    };
    let (none, one, slow) = (train_csv("0"), train_csv("1"), train_csv("0.1"));
    std::fs::remove_dir_all(&root).unwrap();
    assert_eq!(none, one);
    assert_ne!(none, slow);
}
