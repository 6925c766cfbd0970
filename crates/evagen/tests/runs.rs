//! The experiment runner: reproducibility, exact resumption, interruption and clear errors.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use evagen::run::{self, RunOptions, Silent, Status};
use evagen::{Config, Error, EvalPolicy, Trainer};

/// A tiny Pass/CRB run: 100 env steps per iteration, 6 iterations, checkpoints at 300 and 600.
fn config(seed: u64) -> Config {
    config_with(seed, &[])
}

/// [`config`] with `extra` overrides.
fn config_with(seed: u64, extra: &[&str]) -> Config {
    let sets: Vec<String> = [
        "env=pass/CRB",
        "algo=mappo",
        "n_envs=4",
        "rollout_len=25",
        "steps=600",
        "eval_interval=200",
        "eval_episodes=2",
        "checkpoint_interval=300",
        "ppo.epochs=2",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .chain([format!("seed={seed}")])
    .collect();
    Config::resolve(&[], &sets).unwrap()
}

/// Deletes the last checkpoint and the summary of a finished run (a kill after the 300-step
/// checkpoint), resumes it, and returns its logs.
fn kill_and_resume(dir: &Path) -> (String, String) {
    std::fs::remove_file(dir.join("checkpoints").join("step000000000600.ckpt")).unwrap();
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let resumed = run::resume(dir, None, &opts(), &mut Silent).unwrap();
    assert_eq!(resumed.summary.status, Status::Completed);
    (read(&dir.join("train.csv")), read(&dir.join("eval.csv")))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evagen-runs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn opts() -> RunOptions {
    RunOptions { command: "test".into(), stop: Arc::new(AtomicBool::new(false)) }
}

#[test]
fn same_seed_gives_identical_logs_and_resume_after_a_kill_continues_exactly() {
    let (a, b) = (scratch("a"), scratch("b"));
    let ra = run::train(config(0), &a, &opts(), &mut Silent).unwrap();
    let rb = run::train(config(0), &b, &opts(), &mut Silent).unwrap();
    assert_eq!(ra.dir, run::run_dir(&a, &config(0)));
    assert!(ra.dir.ends_with("pass/CRB/mappo/seed0"));
    for f in ["train.csv", "eval.csv", "config.toml"] {
        assert_eq!(read(&ra.dir.join(f)), read(&rb.dir.join(f)), "{f} differs between identical runs");
    }
    assert_eq!(read(&ra.dir.join("train.csv")).lines().count(), 7);
    let eval = read(&ra.dir.join("eval.csv"));
    assert_eq!(eval.lines().count(), 6, "provenance, header, evals at 0, 200, 400, 600");
    assert!(eval.starts_with("# written by: test (evagen build "), "{eval}");
    for f in ["eval_episodes.csv", "perf.csv"] {
        let text = read(&ra.dir.join(f));
        assert!(text.starts_with("# written by: test (evagen build "), "{f}: {text}");
        assert!(text.lines().nth(1).is_some_and(|h| h.starts_with("env_steps,")), "{f}: {text}");
    }
    let meta: serde_json::Value = serde_json::from_str(&read(&ra.dir.join("meta.json"))).unwrap();
    assert_eq!(meta["command"], "test");
    assert!(meta["end_unix"].as_f64().is_some());
    if meta["git_commit"].is_string() {
        // Tests run inside the checkout the binary was built from (`-dirty` while its code
        // differs from the commit).
        let built = meta["build_commit"].as_str().unwrap();
        assert_eq!(built.trim_end_matches("-dirty"), meta["git_commit"], "{meta}");
    }
    let summary: serde_json::Value = serde_json::from_str(&read(&ra.dir.join("summary.json"))).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["env_steps"], 600);
    assert_eq!(summary["budget_env_steps"], 600);
    assert!(summary["env_options"].is_null(), "a GridWorld has no options: {summary}");
    assert_eq!((&summary["command"], &summary["build_commit"]), (&meta["command"], &meta["build_commit"]));

    // A different seed trains differently.
    let c = scratch("c");
    let rc = run::train(config(1), &c, &opts(), &mut Silent).unwrap();
    assert_ne!(read(&ra.dir.join("train.csv")), read(&rc.dir.join("train.csv")));

    // Kill after the 300-step checkpoint: the logs ran ahead of it, the last checkpoint and
    // the summary are missing. Resuming must rewrite exactly the uninterrupted run.
    let (train, eval) = kill_and_resume(&rb.dir);
    assert_eq!(read(&ra.dir.join("train.csv")), train, "train.csv differs after resume");
    assert_eq!(read(&ra.dir.join("eval.csv")), eval, "eval.csv differs after resume");
    // metrics.jsonl: one record per row of both logs, and resumed like them.
    let jsonl = read(&rb.dir.join("metrics.jsonl"));
    assert_eq!(jsonl.lines().count(), 6 + 4, "6 train rows, 4 evaluations");
    assert_eq!(read(&ra.dir.join("metrics.jsonl")), jsonl, "metrics.jsonl differs after resume");
    let meta: serde_json::Value = serde_json::from_str(&read(&rb.dir.join("meta.json"))).unwrap();
    assert_eq!(meta["resumes"][0]["from_env_steps"], 300);
    assert_eq!(meta["resumes"][0]["build_commit"], meta["build_commit"], "a resume records its binary");

    // Killed before its first interval: the step-0 checkpoint restarts it exactly.
    for f in ["step000000000300.ckpt", "step000000000600.ckpt"] {
        std::fs::remove_file(rb.dir.join("checkpoints").join(f)).unwrap();
    }
    std::fs::remove_file(rb.dir.join("summary.json")).unwrap();
    run::resume(&rb.dir, None, &opts(), &mut Silent).unwrap();
    for f in ["train.csv", "eval.csv"] {
        assert_eq!(read(&ra.dir.join(f)), read(&rb.dir.join(f)), "{f} differs after a resume from step 0");
    }

    // Evaluating the finished run reproduces its last evaluation.
    let (steps, policy, e) = run::evaluate(&ra.dir, &run::EvalOptions::default()).unwrap();
    assert_eq!((steps, policy), (600, EvalPolicy::Greedy));
    let last = run::read_eval_curve(&ra.dir).unwrap().pop().unwrap();
    assert_eq!((e.success_rate, e.mean_return), (last.success_rate, last.mean_return));

    // Starting the same run again is refused.
    let err = run::train(config(0), &a, &opts(), &mut Silent).unwrap_err();
    assert!(matches!(err, Error::RunExists(_)), "{err}");
    for d in [a, b, c] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// MACE's bonus on MAPPO is a labelled extension, logs its rewards, and its counts and tables
/// travel through checkpoints: a resumed run's intrinsic rewards equal the uninterrupted run's.
#[test]
fn a_run_with_the_mace_bonus_is_labelled_logs_its_rewards_and_resumes_exactly() {
    let dir = scratch("mace");
    let c = config_with(0, &["bonus=mace", "network.gru=true", "network.chunk_len=5"]);
    assert_eq!(c.label(), "mappo+mace");
    let r = run::train(c, &dir, &opts(), &mut Silent).unwrap();
    assert!(r.dir.ends_with("pass/CRB/mappo+mace/seed0"), "{}", r.dir.display());
    assert_eq!(r.summary.algo, "mappo+mace");
    let train = read(&r.dir.join("train.csv"));
    let header: Vec<&str> = train.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "reward/novelty").unwrap();
    for row in train.lines().skip(1) {
        let novelty: f32 = row.split(',').nth(col).unwrap().parse().unwrap();
        assert!(novelty > 0.0, "novelty reward {novelty} in {row}");
    }
    let (resumed, _) = kill_and_resume(&r.dir);
    assert_eq!(train, resumed, "train.csv differs after resume");
    std::fs::remove_dir_all(dir).unwrap();
}

/// `keep_checkpoints = 1` leaves only the newest checkpoint, the run still resumes, and the
/// retention may change on resume.
#[test]
fn checkpoint_retention_keeps_the_newest() {
    let dir = scratch("keep");
    let r = run::train(config_with(0, &["keep_checkpoints=1"]), &dir, &opts(), &mut Silent).unwrap();
    let names: Vec<String> = std::fs::read_dir(r.dir.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(names, vec!["step000000000600.ckpt".to_string()]);
    // The retention may change on resume (it is not part of what the checkpoint must match).
    let cfg = r.dir.join("config.toml");
    std::fs::write(&cfg, read(&cfg).replace("keep_checkpoints = 1", "keep_checkpoints = 2")).unwrap();
    assert_eq!(run::resume(&r.dir, Some(800), &opts(), &mut Silent).unwrap().summary.env_steps, 800);
    let mut names: Vec<String> = std::fs::read_dir(r.dir.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names, ["step000000000600.ckpt", "step000000000800.ckpt"]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_recurrent_run_split_over_two_threads_is_reproducible() {
    // The fused learner cuts every minibatch into `threads` pieces and adds their gradients
    // in piece order, so the pool's scheduling cannot change a result.
    let with = |c: Config| {
        let mut c = c;
        c.threads = 2;
        c.network.gru = true;
        c.network.chunk_len = 5;
        c
    };
    let (a, b) = (scratch("threads_a"), scratch("threads_b"));
    let ra = run::train(with(config(3)), &a, &opts(), &mut Silent).unwrap();
    let rb = run::train(with(config(3)), &b, &opts(), &mut Silent).unwrap();
    for f in ["train.csv", "eval.csv"] {
        assert_eq!(read(&ra.dir.join(f)), read(&rb.dir.join(f)), "{f} differs between identical runs");
    }
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn interrupt_checkpoints_and_resume_finishes_and_bad_checkpoints_are_refused() {
    let dir = scratch("stop");
    let stop = RunOptions { command: "test".into(), stop: Arc::new(AtomicBool::new(true)) };
    let out = run::train(config(2), &dir, &stop, &mut Silent).unwrap();
    assert_eq!(out.summary.status, Status::Interrupted);
    assert_eq!(out.summary.env_steps, 100);
    let ckpt = run::latest_checkpoint(&out.dir).unwrap();
    assert!(ckpt.ends_with("step000000000100.ckpt"));

    // A config that differs from the checkpoint's is a clear error.
    let cfg_path = out.dir.join("config.toml");
    let original = read(&cfg_path);
    std::fs::write(&cfg_path, original.replace("lr = 0.0005", "lr = 0.001")).unwrap();
    let err = run::resume(&out.dir, None, &opts(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("different config") && err.contains("ppo.lr: 0.0005 → 0.001"), "{err}");
    assert!(!err.contains("n_envs"), "only the keys that differ: {err}");
    std::fs::write(&cfg_path, &original).unwrap();

    // A budget at or below the steps done is refused, and the config is left alone.
    let err = run::resume(&out.dir, Some(100), &opts(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("`steps` = 100") && err.contains("100 env steps already"), "{err}");
    assert_eq!(read(&cfg_path), original);

    // While another process holds the run directory, a resume is refused.
    let holder = std::fs::File::open(out.dir.join(".lock")).unwrap();
    holder.lock().unwrap();
    let err = run::resume(&out.dir, Some(800), &opts(), &mut Silent).unwrap_err();
    assert!(matches!(err, Error::RunLocked(_)), "{err}");
    holder.unlock().unwrap();

    // Resuming finishes the budget (a longer one, here).
    let done = run::resume(&out.dir, Some(800), &opts(), &mut Silent).unwrap();
    assert_eq!(done.summary.status, Status::Completed);
    assert_eq!(done.summary.env_steps, 800);
    // Resuming a finished run without a larger budget is an error, not a rewrite of its summary.
    let summary = read(&out.dir.join("summary.json"));
    let err = run::resume(&out.dir, None, &opts(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("finished its 800 env steps") && err.contains("--steps"), "{err}");
    assert_eq!(read(&out.dir.join("summary.json")), summary);

    // A corrupt checkpoint is an error, never a fresh start.
    let ckpt = run::latest_checkpoint(&out.dir).unwrap();
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&ckpt, bytes).unwrap();
    let err = run::resume(&out.dir, Some(900), &opts(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("checksum"), "{err}");
    let err = run::evaluate(&out.dir, &run::EvalOptions { episodes: Some(1), ..Default::default() })
        .unwrap_err()
        .to_string();
    assert!(err.contains("checksum"), "{err}");

    // Not a run directory.
    let err = run::resume(&dir, None, &opts(), &mut Silent).unwrap_err();
    assert!(matches!(err, Error::NotARun(_)), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_nan_loss_stops_training_with_the_step_and_the_loss() {
    let config =
        Config::resolve(&[], &["n_envs=2".into(), "rollout_len=8".into(), "steps=64".into()]).unwrap();
    let mut trainer = Trainer::new(config, common::corridor(true)).unwrap();
    let err = trainer.iterate().unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::NonFiniteLoss { step: 16, .. }), "{msg}");
    assert!(msg.contains("non-finite") && msg.contains("at env step 16"), "{msg}");
}

/// `eval_policy = "sample"` draws actions from the policy on a fixed stream: the same episodes at
/// every call, and not the greedy ones (an untrained policy on Pass/VMD, whose return counts the
/// coins on the path taken).
#[test]
fn sampled_evaluation_is_reproducible_and_differs_from_greedy() {
    let eval = |policy: &str| {
        let sets =
            ["env=pass/VMD", "n_envs=4", "rollout_len=10", "steps=40", &format!("eval_policy={policy}")]
                .map(String::from);
        let c = Config::resolve(&[], &sets).unwrap();
        let factory = evagen::trainer::registry_factory(&c);
        let mut t = Trainer::new(c, factory).unwrap();
        let (a, b) = (t.evaluate(8).unwrap(), t.evaluate(8).unwrap());
        assert_eq!((a.mean_length, a.mean_return), (b.mean_length, b.mean_return), "{policy}");
        a.mean_return
    };
    assert_ne!(eval("greedy"), eval("sample"));
    let err = Config::resolve(&[], &["eval_policy=argmax".into()]).unwrap_err().to_string();
    assert!(err.contains("eval_policy"), "{err}");
}

/// The first row of `csv` whose `column` is filled, and how many rows are.
fn filled(csv: &str, column: &str) -> usize {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == column).unwrap_or_else(|| panic!("no {column} in {header:?}"));
    csv.lines().skip(1).filter(|row| !row.split(',').nth(col).unwrap().is_empty()).count()
}

/// CMiMC's views, MI critic and their optimizers travel through checkpoints (messages lost and
/// corrupted on the way): a resumed run's logs equal the uninterrupted run's.
#[test]
fn a_cmimc_run_logs_its_mi_term_and_resumes_exactly() {
    let dir = scratch("cmimc");
    let c = config_with(0, &["algo=cmimc", "eva.drop_prob=0.3", "eva.noise_std=0.2"]);
    let r = run::train(c, &dir, &opts(), &mut Silent).unwrap();
    let train = read(&r.dir.join("train.csv"));
    assert_eq!(filled(&train, "mi/jsd_loss"), 6, "every iteration trains the views");
    let (resumed, eval) = kill_and_resume(&r.dir);
    assert_eq!(train, resumed, "train.csv differs after resume");
    assert_eq!(
        eval.lines().count(),
        6,
        "evaluations at 0, 200, 400, 600, the header and the provenance line"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// ExplabOff's estimators, buffers and running episodes travel through checkpoints: on
/// 2m_vs_1z (episodes end within a rollout) its bonus starts at 8 good samples, and a resumed
/// run's logs, the bonus included, equal the uninterrupted run's.
#[test]
fn an_explaboff_run_starts_its_bonus_and_resumes_exactly() {
    let dir = scratch("explaboff");
    let c = config_with(0, &["algo=explaboff", "env=2m_vs_1z/CBC", "explaboff.start=8"]);
    let r = run::train(c, &dir, &opts(), &mut Silent).unwrap();
    let train = read(&r.dir.join("train.csv"));
    assert!(filled(&train, "mi/bonus") >= 2, "the bonus starts:\n{train}");
    let (resumed, _) = kill_and_resume(&r.dir);
    assert_eq!(train, resumed, "train.csv differs after resume");
    std::fs::remove_dir_all(dir).unwrap();
}

/// `resume_from` an earlier checkpoint: the logs are cut back to it and rerun (bit-identically,
/// from an interval checkpoint), the later checkpoint is kept under `checkpoints/superseded/`,
/// and a step without a checkpoint is refused naming the ones there are.
#[test]
fn resuming_from_an_earlier_checkpoint_supersedes_the_later_ones() {
    let dir = scratch("resume-from");
    let r = run::train(config(0), &dir, &opts(), &mut Silent).unwrap();
    let train = read(&r.dir.join("train.csv"));
    let err = run::resume_from(&r.dir, None, 250, &opts(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("250") && err.contains("300"), "{err}");
    let again = run::resume_from(&r.dir, None, 300, &opts(), &mut Silent).unwrap();
    assert_eq!(again.summary.env_steps, 600);
    assert_eq!(read(&r.dir.join("train.csv")), train, "rerun from 300 exactly");
    assert!(r.dir.join("checkpoints/superseded/step000000000600.ckpt").is_file());
    assert!(r.dir.join("checkpoints/step000000000600.ckpt").is_file(), "a new one written");
    let meta = read(&r.dir.join("meta.json"));
    assert!(meta.contains("\"superseded\"") && meta.contains("step000000000600.ckpt"), "{meta}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Asks the run to stop (as Ctrl-C does) once it reaches `at` env steps.
struct StopAt {
    at: u64,
    flag: Arc<AtomicBool>,
}

impl run::Observer for StopAt {
    fn started(&mut self, _dir: &Path, _env_steps: u64, _total: u64) {}
    fn iteration(&mut self, p: &run::Progress<'_>) {
        if p.stats.env_steps >= self.at {
            self.flag.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
}

/// A Ctrl-C between two checkpoint intervals (at 400 of 600, the interval 300): the resumed
/// run's logs equal the uninterrupted run's byte for byte — the training envs are rebuilt from
/// the last reseed and stepped through the actions since, with the episode starts and GRU
/// states of the moment — for GridWorld and combat, MLP and GRU, PPO, MACE's bonus and EVA-Gen.
#[test]
fn an_interrupt_between_checkpoints_resumes_bit_identically() {
    let cases: [(&str, &[&str]); 4] = [
        ("mlp", &[]),
        ("gru", &["network.gru=true", "network.chunk_len=5"]),
        ("combat-mace", &["env=2m_vs_1z/CBC", "bonus=mace", "network.gru=true", "network.chunk_len=5"]),
        ("eva-gen", &["algo=eva-gen", "eva.aux_batch=32", "eva.aux_updates=2"]),
    ];
    for (name, extra) in cases {
        let (a, b) = (scratch(&format!("whole-{name}")), scratch(&format!("cut-{name}")));
        let whole = run::train(config_with(1, extra), &a, &opts(), &mut Silent).unwrap();
        let flag = Arc::new(AtomicBool::new(false));
        let stop = RunOptions { command: "test".into(), stop: flag.clone() };
        let cut = run::train(config_with(1, extra), &b, &stop, &mut StopAt { at: 400, flag }).unwrap();
        assert_eq!((cut.summary.status, cut.summary.env_steps), (Status::Interrupted, 400), "{name}");
        let resumed = run::resume(&cut.dir, None, &opts(), &mut Silent).unwrap();
        assert_eq!(resumed.summary.env_steps, 600);
        for log in ["train.csv", "eval.csv"] {
            assert_eq!(read(&cut.dir.join(log)), read(&whole.dir.join(log)), "{name}: {log}");
        }
        std::fs::remove_dir_all(a).unwrap();
        std::fs::remove_dir_all(b).unwrap();
    }
}
