//! `evagen table` on fixture run directories: the values by hand, missing and unfinished runs,
//! bold for the best, and the Markdown and LaTeX output against golden files.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

/// A run of the fixture sweep (`env`, `algo`, `seed`) with its summary's `status` and an
/// `eval.csv` of (env steps, SR, return).
fn fixture_run(dir: &Path, status: &str, rows: &[(u64, f64, f64)]) {
    let parts: Vec<&str> = dir.iter().rev().take(4).map(|p| p.to_str().unwrap()).collect();
    let (seed, algo, env) = (&parts[0][4..], parts[1], format!("{}/{}", parts[3], parts[2]));
    let sets = [
        format!("env=\"{env}\""),
        format!("algo=\"{algo}\""),
        format!("seed={seed}"),
        "steps=1000".into(),
        "n_envs=1".into(),
        "rollout_len=100".into(),
    ];
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    common::fixture_run(dir, &sets, Some(status), rows);
}

/// pass/CRB and 2m_vs_1z/CBC × MAPPO and EVA-Gen × seeds 0, 1 at 1000 env steps: MAPPO has every
/// run; EVA-Gen one pass/CRB seed, an interrupted combat seed and nothing else.
fn fixtures() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evagen-table-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("t.toml"),
        "name = \"fixture\"\nsteps = 1000\nseeds = [0, 1]\nenvs = [\"pass/CRB\", \"2m_vs_1z/CBC\"]\nout = \"runs\"\nset = [\"n_envs=1\", \"rollout_len=100\"]\n\
         [[algos]]\nalgo = \"mappo\"\n[[algos]]\nalgo = \"eva-gen\"\n",
    )
    .unwrap();
    let run = |p: &str| dir.join("runs").join(p);
    fixture_run(
        &run("pass/CRB/mappo/seed0"),
        "completed",
        &[(0, 0.0, 0.0), (500, 0.5, 50.0), (1000, 1.0, 100.0)],
    );
    fixture_run(&run("pass/CRB/mappo/seed1"), "completed", &[(0, 0.0, 0.0), (1000, 0.5, 50.0)]);
    fixture_run(&run("pass/CRB/eva-gen/seed0"), "completed", &[(0, 1.0, 100.0), (1000, 1.0, 100.0)]);
    fixture_run(&run("2m_vs_1z/CBC/mappo/seed0"), "completed", &[(0, 0.0, 0.0), (1000, 0.25, 5.0)]);
    fixture_run(&run("2m_vs_1z/CBC/mappo/seed1"), "completed", &[(0, 0.0, 0.0), (1000, 0.75, 15.0)]);
    fixture_run(&run("2m_vs_1z/CBC/eva-gen/seed0"), "interrupted", &[(0, 0.0, 0.0), (500, 1.0, 20.0)]);
    dir
}

fn table(dir: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_evagen"))
        .arg("table")
        .arg("t.toml")
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// The golden file `name`; `EVAGEN_BLESS=1` rewrites it with `got` first (after a reviewed
/// change of the layout).
fn golden(name: &str, got: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name);
    if std::env::var_os("EVAGEN_BLESS").is_some() {
        std::fs::write(&path, got).unwrap();
    }
    std::fs::read_to_string(path).unwrap()
}

/// By hand: MAPPO on pass/CRB has SR 100 and 50 (75.0 ± 35.4) and AUC 50 and 25 (the
/// trapezoids 125 + 375 and 250 over 1000 steps; 37.5 ± 17.7); EVA-Gen's one seed 100 / 100
/// is the best (bold); on 2m_vs_1z WR 25 and 75, ER 5 and 15; EVA-Gen's interrupted run is not
/// an entry ("–"). IQM of MAPPO's four primary values (25, 50, 75, 100) is (50 + 75)/2 = 62.5;
/// P(EVA-Gen > MAPPO) on the one shared task is (½ + 1)/2 = 0.75.
#[test]
fn the_table_fills_cells_by_hand_and_matches_its_golden_files() {
    let dir = fixtures();
    let md = table(&dir, &[]);
    for want in [
        "| pass/CRB (SR %, AUC %) | 75.0 ± 35.4 / 37.5 ± 17.7 | **100.0 / 100.0 (n=1)** |",
        "| 2m_vs_1z/CBC (WR %, ER) | **50.0 ± 35.4 / 10.0 ± 7.1** | – |",
        "- mappo: IQM 62.5",
        "P(eva-gen > mappo) = 0.75",
        "2 of 4 cells have fewer than 2 completed seeds",
    ] {
        assert!(md.contains(want), "missing {want:?} in\n{md}");
    }
    assert_eq!(md, golden("table.md", &md));
    // Every pair, left column first: MAPPO against EVA-Gen is the complement of the line above.
    let pairs = table(&dir, &["--all-pairs"]);
    assert!(pairs.contains("P(mappo > eva-gen) = 0.25") && !pairs.contains("P(eva-gen > mappo)"), "{pairs}");
    let tex = table(&dir, &["--format", "tex"]);
    assert_eq!(tex, golden("table.tex", &tex));
    let csv = table(&dir, &["--format", "csv"]);
    assert!(csv.lines().any(|l| l == "pass/CRB,SR %,mappo,2,75,35.35533905932738,100;50"), "{csv}");
    let json_path = dir.join("m.json");
    table(&dir, &["--json", json_path.to_str().unwrap()]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    // Runs without a per-episode log export each evaluation's mean as its one value.
    let seed1 = &json["gridworld"]["pass/CRB"]["mappo"]["seed_1"];
    assert_eq!(seed1["absolute_metrics"]["success_rate"][0], 0.5);
    assert_eq!(seed1["step_1"]["step_count"], 1000);
    assert_eq!(json["combat"]["2m_vs_1z/CBC"]["mappo"]["seed_0"]["step_1"]["win_rate"][0], 0.25);

    // The paper's numbers beside ours (`--paper`); a malformed paper file is refused by line.
    let paper = "env,algo,primary,secondary\npass/CRB,mappo,80,41.5\n2m_vs_1z/CBC,eva-gen,55,\n";
    std::fs::write(dir.join("paper.csv"), paper).unwrap();
    let with = table(&dir, &["--paper", "paper.csv"]);
    assert!(with.contains("| 75.0 ± 35.4 / 37.5 ± 17.7 [paper 80.0 / 41.5] |"), "{with}");
    assert!(with.contains("| – [paper 55.0 / –] |"), "{with}");
    assert!(with.contains("**100.0 / 100.0 (n=1)** |"), "cells without a paper row unchanged: {with}");
    assert!(
        with.contains("[paper …]: the paper's values, from paper.csv"),
        "the caption names the file: {with}"
    );
    std::fs::write(dir.join("bad.csv"), "env,algo,primary,secondary\n3m/CBC,mappo,36.7%,\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_evagen"))
        .args(["table", "t.toml", "--paper", "bad.csv"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("bad.csv line 2: primary `36.7%` is not a number"),
        "{err}"
    );

    // The same runs split over two archives (`--runs A --runs B`) give the same table; a run
    // is read from the first root that has it.
    let other = dir.join("other");
    std::fs::create_dir_all(other.join("2m_vs_1z")).unwrap();
    std::fs::rename(dir.join("runs/2m_vs_1z/CBC"), other.join("2m_vs_1z/CBC")).unwrap();
    assert_ne!(table(&dir, &[]), md, "the combat runs have moved");
    assert_eq!(table(&dir, &["--runs", "runs", "--runs", "other"]), md);
    assert_eq!(table(&dir, &["--runs", "other", "--runs", "runs"]), md);
    std::fs::remove_dir_all(dir).unwrap();
}
