//! The experiment layer never presents the wrong runs as the asked-for ones: a sweep's runs are
//! identified by everything that defines them, a table reads every cell at the sweep's budget,
//! `report` and `plot` keep incomparable runs apart and show killed ones, damaged logs and
//! oversized inputs are refused with their figures, and nothing is ignored without a word.

use std::path::Path;

mod common;
use common::{TINY_SWEEP as TINY, evagen, fails, fixture_run, ok, scratch};

fn plan(dir: &Path, file: &str) -> Vec<serde_json::Value> {
    let text = ok(&evagen(&["sweep", "plan", file, "--json"], dir));
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn a_sweep_takes_a_directory_for_its_run_only_when_every_setting_matches() {
    let dir = scratch("experiments-identity");
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
    ok(&evagen(&["sweep", "run", "tiny.toml", "--workers", "2"], &dir));
    assert!(plan(&dir, "tiny.toml").iter().all(|r| r["progress"] == "completed"));

    // marl-eval's export: every evaluation step with one value per episode, rates as fractions,
    // the same metric set on every step of every run (what marl-eval's DiagnoseData checks).
    ok(&evagen(&["table", "tiny.toml", "--json", "m.json"], &dir));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).unwrap()).unwrap();
    let tasks = json["gridworld"].as_object().unwrap();
    assert_eq!(tasks.len(), 2);
    for methods in tasks.values() {
        let methods = methods.as_object().unwrap();
        assert_eq!(methods.keys().collect::<Vec<_>>(), ["ippo", "mappo"]);
        for runs in methods.values() {
            let runs = runs.as_object().unwrap();
            assert_eq!(runs.len(), 2);
            for run in runs.values() {
                let steps = run.as_object().unwrap();
                assert_eq!(steps.len(), 4, "evaluations at 0, 50 and 100, and absolute_metrics: {run}");
                for (k, key) in ["step_0", "step_1", "step_2"].iter().enumerate() {
                    assert_eq!(steps[*key]["step_count"], k as u64 * 50);
                }
                for step in steps.values() {
                    let mut names: Vec<&String> =
                        step.as_object().unwrap().keys().filter(|k| *k != "step_count").collect();
                    names.sort();
                    assert_eq!(names, ["return", "success_rate"]);
                    let sr = step["success_rate"].as_array().unwrap();
                    assert_eq!(sr.len(), 3, "one value per evaluation episode");
                    assert!(sr.iter().all(|v| v == 0.0 || v == 1.0));
                }
            }
        }
    }

    // The sampled protocol evaluates each run's checkpoint at the budget, or without it (an
    // archive) reads the same evaluation from the summary, written when the run completed.
    let sampled = ok(&evagen(&["table", "tiny.toml", "--protocol", "sampled"], &dir));
    for s in 0..2 {
        std::fs::remove_dir_all(dir.join(format!("runs/pass/PFS/mappo/seed{s}/checkpoints"))).unwrap();
    }
    assert_eq!(ok(&evagen(&["table", "tiny.toml", "--protocol", "sampled"], &dir)), sampled);

    // A method's settings edited after its runs completed: those runs are not the sweep's any
    // more, for `plan`, `run` and `table` alike, until forced (which keeps the old ones aside).
    std::fs::write(
        dir.join("tiny.toml"),
        TINY.replace("algo = \"ippo\"", "algo = \"ippo\"\nset = [\"ppo.lr=1e-3\"]"),
    )
    .unwrap();
    let rows = plan(&dir, "tiny.toml");
    assert_eq!(rows.iter().filter(|r| r["progress"] == "differs").count(), 4);
    assert_eq!(rows[2]["differs"][0], "ppo.lr: 0.0005 → 0.001");
    let err = fails(&evagen(&["sweep", "run", "tiny.toml", "--workers", "2"], &dir));
    assert!(
        err.contains("4 runs of the sweep differ") && err.contains("ppo.lr") && err.contains("--force"),
        "{err}"
    );
    let err = fails(&evagen(&["table", "tiny.toml"], &dir));
    assert!(err.contains("pass/CRB/ippo/seed0") && err.contains("ppo.lr: 0.0005 → 0.001"), "{err}");
    ok(&evagen(&["sweep", "run", "tiny.toml", "--index", "2", "--force", "--quiet"], &dir));
    assert!(dir.join("runs/pass/CRB/ippo/seed0.replaced1/summary.json").is_file(), "the old run is kept");
    assert_eq!(plan(&dir, "tiny.toml")[2]["progress"], "completed");

    // Listed twice: a seed, or two entries of one algorithm without their own labels.
    std::fs::write(dir.join("twice.toml"), TINY.replace("seeds = [0, 1]", "seeds = [0, 0]")).unwrap();
    let err = fails(&evagen(&["sweep", "plan", "twice.toml"], &dir));
    assert!(err.contains("seed `0` is listed twice"), "{err}");
    let two = TINY.replace("algo = \"ippo\"", "algo = \"mappo\"\nset = [\"ppo.lr=1e-3\"]");
    std::fs::write(dir.join("twice.toml"), &two).unwrap();
    let err = fails(&evagen(&["sweep", "plan", "twice.toml"], &dir));
    assert!(err.contains("method label `mappo` is listed twice") && err.contains("`label`"), "{err}");
    std::fs::write(
        dir.join("twice.toml"),
        two.replace("set = [\"ppo.lr=1e-3\"]", "set = [\"ppo.lr=1e-3\"]\nlabel = \"mappo-lr\""),
    )
    .unwrap();
    let rows = plan(&dir, "twice.toml");
    assert_eq!(rows[2]["algo"], "mappo-lr");
    assert!(rows[2]["dir"].as_str().unwrap().ends_with("pass/CRB/mappo-lr/seed0"));

    // Config paths are the sweep file's own: the same plan from any working directory.
    std::fs::create_dir_all(dir.join("tables")).unwrap();
    std::fs::write(dir.join("epochs.toml"), "[ppo]\nepochs = 3\n").unwrap();
    std::fs::write(
        dir.join("tables/s.toml"),
        TINY.replace("out = \"runs\"", "out = \"runs\"\nconfigs = [\"../epochs.toml\"]"),
    )
    .unwrap();
    let from_root = ok(&evagen(&["sweep", "plan", "tables/s.toml"], &dir));
    assert_eq!(
        ok(&evagen(&["sweep", "plan", "s.toml"], &dir.join("tables"))).lines().count(),
        from_root.lines().count()
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A combat run made before the rules were versioned (its config has no `combat.rules`) is of
/// older rules: the sweep that would have made it refuses it by name, its table does not count it,
/// and a report labels it apart from a run of today's rules.
#[test]
fn a_combat_run_of_older_rules_is_never_taken_for_one_of_todays() {
    let dir = scratch("experiments-rules");
    let sweep = TINY
        .replace(r#"envs = ["pass/CRB", "pass/PFS"]"#, r#"envs = ["2m_vs_1z/dense"]"#)
        .replace("seeds = [0, 1]", "seeds = [0]")
        .replace("[[algos]]\nalgo = \"ippo\"\n", "");
    std::fs::write(dir.join("c.toml"), &sweep).unwrap();
    ok(&evagen(&["sweep", "run", "c.toml", "--workers", "1"], &dir));
    let run = dir.join("runs/2m_vs_1z/dense/mappo/seed0");
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("rules = \"smaclite\""), "every run names its rules: {config}");
    std::fs::create_dir_all(dir.join("old/2m_vs_1z/dense/mappo")).unwrap();
    let old = dir.join("old/2m_vs_1z/dense/mappo/seed0");
    std::fs::rename(&run, &old).unwrap();
    std::fs::write(old.join("config.toml"), config.replace("rules = \"smaclite\"\n", "")).unwrap();
    std::fs::write(dir.join("old.toml"), sweep.replace(r#"out = "runs""#, r#"out = "old""#)).unwrap();

    assert_eq!(plan(&dir, "old.toml")[0]["differs"][0], "combat.rules: \"before_smaclite\" → \"smaclite\"");
    let err = fails(&evagen(&["sweep", "run", "old.toml", "--workers", "1"], &dir));
    assert!(err.contains("combat.rules") && err.contains("--force"), "{err}");
    let err = fails(&evagen(&["table", "old.toml"], &dir));
    assert!(err.contains("combat.rules: \"before_smaclite\" → \"smaclite\""), "{err}");

    ok(&evagen(&["sweep", "run", "c.toml", "--workers", "1"], &dir));
    std::fs::rename(&old, dir.join("runs/2m_vs_1z/dense/mappo/seed1")).unwrap();
    let table = ok(&evagen(&["report", "runs"], &dir));
    assert_eq!(table.lines().skip(2).count(), 2, "two groups, never merged:\n{table}");
    assert!(table.contains("rules=before_smaclite"), "{table}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A sweep of 50 env steps over fixture runs: one trained to 100 (cut at 50: SR 50, AUC over
/// [0, 50] = 0.5 · 0.5 = 25 %), one short of the budget (not an entry), one evaluated only past it.
#[test]
fn a_table_reads_every_cell_at_the_sweeps_budget() {
    let dir = scratch("experiments-budget");
    let sweep = "name = \"b\"\nsteps = 50\nseeds = [0, 1]\nenvs = [\"pass/CRB\"]\nout = \"runs\"\nset = [\"n_envs=1\", \"rollout_len=10\"]\n[[algos]]\nalgo = \"mappo\"\n";
    std::fs::write(dir.join("b.toml"), sweep).unwrap();
    let sets = |seed: &'static str, steps: &'static str| {
        ["env=\"pass/CRB\"", "n_envs=1", "rollout_len=10", seed, steps]
    };
    fixture_run(
        &dir.join("runs/pass/CRB/mappo/seed0"),
        &sets("seed=0", "steps=100"),
        Some("completed"),
        &[(0, 0.0, 0.0), (50, 0.5, 50.0), (100, 1.0, 100.0)],
    );
    fixture_run(
        &dir.join("runs/pass/CRB/mappo/seed1"),
        &sets("seed=1", "steps=40"),
        Some("completed"),
        &[(0, 0.0, 0.0), (40, 1.0, 100.0)],
    );
    let md = ok(&evagen(&["table", "b.toml"], &dir));
    assert!(md.contains("| pass/CRB (SR %, AUC %) | **50.0 / 25.0 (n=1)** |"), "{md}");
    fixture_run(
        &dir.join("runs/pass/CRB/mappo/seed1"),
        &sets("seed=1", "steps=100"),
        Some("completed"),
        &[(0, 0.0, 0.0), (100, 1.0, 100.0)],
    );
    let err = fails(&evagen(&["table", "b.toml"], &dir));
    assert!(
        err.contains("no evaluation at the sweep's budget of 50 env steps (evaluated at 0, 100)"),
        "{err}"
    );
    let err = fails(&evagen(&["table", "b.toml", "--runs", "/nonexistent"], &dir));
    assert!(err.contains("/nonexistent: no such directory"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn report_and_plot_keep_incomparable_runs_apart_and_show_killed_ones() {
    let dir = scratch("experiments-groups");
    let runs = dir.join("runs");
    let rows = [(0, 0.0, 0.0), (50_000, 0.5, 50.0), (100_000, 1.0, 100.0)];
    fixture_run(&runs.join("a/seed0"), &["seed=0", "steps=300000"], Some("completed"), &rows);
    fixture_run(&runs.join("a/seed1"), &["seed=1", "steps=300000"], Some("completed"), &rows[..2]);
    fixture_run(&runs.join("b/seed0"), &["seed=0", "steps=100000"], Some("completed"), &rows);
    fixture_run(&runs.join("c/seed0"), &["seed=0", "steps=300000", "ppo.lr=1e-3"], None, &rows[..2]);
    let table = ok(&evagen(&["report", "runs"], &dir));
    let lines: Vec<&str> = table.lines().skip(2).collect();
    assert_eq!(lines.len(), 3, "three groups, never merged:\n{table}");
    assert!(lines.iter().any(|l| l.contains("| mappo [ppo.lr=0.0005, steps=100000] |")), "{table}");
    let killed = "| mappo [ppo.lr=0.001, steps=300000] | 1 | s0: interrupted (killed: no summary) |";
    assert!(lines.iter().any(|l| l.contains(killed)), "{table}");
    let both =
        lines.iter().find(|l| l.contains("[ppo.lr=0.0005, steps=300000]")).expect("the two-seed group");
    assert!(
        both.contains("| 2 |") && both.contains("seeds end at different steps: s0 100k, s1 50k"),
        "{table}"
    );
    let plot = evagen(&["plot", "runs", "--out", "p.svg"], &dir);
    assert!(String::from_utf8_lossy(&plot.stderr).contains("seeds end at different steps"));
    let svg = std::fs::read_to_string(dir.join("p.svg")).unwrap();
    assert!(
        ok(&plot).contains("3 curves from 4 runs") && svg.contains("[ppo.lr=0.0005, steps=100000]"),
        "{svg}"
    );

    // Damaged logs are refused, naming the row: a value that is not a number, a row cut short.
    let eval = runs.join("b/seed0/eval.csv");
    let good = std::fs::read_to_string(&eval).unwrap();
    std::fs::write(&eval, good.replace("50000,2,0.5", "50000,2,NaN")).unwrap();
    let err = fails(&evagen(&["report", "runs"], &dir));
    assert!(err.contains("`NaN` is not a finite number") && err.contains("b/seed0/eval.csv"), "{err}");
    std::fs::write(&eval, format!("{good}150000,2,1")).unwrap();
    let err = fails(&evagen(&["plot", "runs", "--out", "p.svg"], &dir));
    assert!(err.contains("3 fields, the header has 5"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A run whose logs are damaged before its checkpoint, or whose meta.json is unreadable, is not
/// resumed, and the failed resume leaves every file as it was.
#[test]
fn a_resume_that_cannot_start_changes_nothing() {
    let dir = scratch("experiments-resume");
    let args = [
        "train",
        "--env",
        "pass/CRB",
        "--steps",
        "200",
        "--quiet",
        "--out",
        "runs",
        "--set",
        "n_envs=2",
        "--set",
        "rollout_len=25",
        "--set",
        "eval_interval=50",
        "--set",
        "checkpoint_interval=100",
        "--set",
        "eval_episodes=2",
        "--set",
        "ppo.epochs=1",
    ];
    ok(&evagen(&args, &dir));
    let run = dir.join("runs/pass/CRB/mappo/seed0");
    let files = |names: &[&str]| {
        names.iter().map(|n| std::fs::read_to_string(run.join(n)).unwrap()).collect::<Vec<_>>()
    };
    let eval = std::fs::read_to_string(run.join("eval.csv")).unwrap();
    let damaged: String = eval
        .lines()
        .map(|l| if l.starts_with("100,") { "100,2,0\n".to_string() } else { format!("{l}\n") })
        .collect();
    std::fs::write(run.join("eval.csv"), &damaged).unwrap();
    let before = files(&["config.toml", "eval.csv", "train.csv", "meta.json"]);
    let err = fails(&evagen(&["train", "--resume", "runs/pass/CRB/mappo/seed0", "--steps", "400"], &dir));
    assert!(err.contains("eval.csv line") && err.contains("`100,2,0`") && err.contains("repair"), "{err}");
    assert_eq!(files(&["config.toml", "eval.csv", "train.csv", "meta.json"]), before);
    std::fs::write(run.join("eval.csv"), &eval).unwrap();
    std::fs::write(run.join("meta.json"), "{not json").unwrap();
    let err = fails(&evagen(&["train", "--resume", "runs/pass/CRB/mappo/seed0", "--steps", "400"], &dir));
    assert!(err.contains("meta.json"), "{err}");
    assert!(
        files(&["config.toml"])[0].contains("steps = 200"),
        "the budget is written only once the resume starts"
    );

    // Sizes beyond the machine are refused with their figures.
    let err =
        fails(&evagen(&["eval", "--run", "runs/pass/CRB/mappo/seed0", "--episodes", "100000000"], &dir));
    assert!(err.contains("100000000 episodes") && err.contains("GiB"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn oversized_ignored_and_conflicting_inputs_are_refused_by_name() {
    let dir = scratch("experiments-inputs");
    let cases: &[(&[&str], &str)] = &[
        (
            &["train", "--env", "pass/CRB", "--set", "n_envs=1000000", "--steps", "1000000000000"],
            "n_envs = 1000000",
        ),
        (&["bench", "env", "pass/CRB", "--envs", "100000000"], "GiB"),
        (&["bench", "env", "pass/CRB", "--threads", "100000"], "at most 256"),
        (&["plot", ".", "--out", "x.png", "--width", "100000", "--height", "100000"], "8192 × 8192"),
        (&["train"], "nothing to train"),
        (&["train", "--env", "pass/CRB", "--checkpoint", "5"], "give --resume DIR too"),
        (&["train", "--env", "pass/CRB", "--set", "eva.ddim_steps=1"], "would be ignored"),
        (&["train", "--env", "pass/CRB", "--set", "combat.enemy_ai=retarget"], "only combat envs read it"),
        (&["train", "--env", "pass/CRB", "--set", "env=pass/PFS"], "--env and --set env=… both given"),
        (&["report", ".", "--threshold", "2"], "a success rate in (0, 1]"),
        (&["bench", "train", "--iterations", "0"], "--iterations must be at least 1"),
        (&["config", "--set", "n_envs=99999999999999999999"], "an integer out of range"),
        (&["config", "--set", "n_envs=-1"], "`n_envs` = -1"),
        (&["config", "--set", "ppo.epochs=many"], "expected an integer"),
    ];
    for (args, want) in cases {
        let err = fails(&evagen(args, &dir));
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("Some(") && !err.contains("merged config"), "{args:?}: {err}");
    }
    std::fs::write(dir.join("c.toml"), "[ppo]\nepochz = 4\n").unwrap();
    let err = fails(&evagen(&["config", "--config", "c.toml"], &dir));
    assert!(err.contains("config file c.toml: unknown config key `ppo.epochz`"), "{err}");
    std::fs::write(dir.join("eval.csv"), "env_steps\n").unwrap();
    let err = fails(&evagen(&["config", "--config", "eval.csv"], &dir));
    assert!(err.contains("cannot parse config file eval.csv"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}
