//! `evagen plot` on fixture runs: a PNG of the asked size with the curves drawn in it, an SVG
//! with the legend, and clear refusals of a bad output name or an empty directory.

use std::path::Path;
use std::process::{Command, Output};

mod common;

/// A run directory with a summary and an evaluation curve of success rates `sr`, every 100 k.
fn fixture_run(dir: &Path, algo: &str, seed: u64, sr: &[f32]) {
    let rows: Vec<(u64, f64, f64)> = sr
        .iter()
        .enumerate()
        .map(|(k, s)| (k as u64 * 100_000, f64::from(*s), 100.0 * f64::from(*s)))
        .collect();
    let (algo, seed) = (format!("algo=\"{algo}\""), format!("seed={seed}"));
    common::fixture_run(dir, &["env=\"pass/PFS\"", &algo, &seed, "steps=1000000"], Some("completed"), &rows);
}

fn plot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_evagen")).arg("plot").args(args).output().expect("evagen runs")
}

#[test]
fn plots_fixture_runs_to_png_and_svg_and_refuses_bad_input() {
    let root = std::env::temp_dir().join(format!("evagen-cli-plot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let runs = root.join("runs");
    fixture_run(&runs.join("pass/PFS/mappo/seed0"), "mappo", 0, &[0.0, 0.5, 1.0, 1.0]);
    fixture_run(&runs.join("pass/PFS/mappo/seed1"), "mappo", 1, &[0.0, 0.2, 0.8, 1.0]);
    fixture_run(&runs.join("pass/PFS/eva-gen/seed0"), "eva-gen", 0, &[0.0, 0.0, 0.3, 0.9]);
    let (png, svg) = (root.join("curves.png"), root.join("curves.svg"));
    let runs_arg = runs.to_str().unwrap();

    let out = plot(&[runs_arg, "--out", png.to_str().unwrap(), "--width", "640", "--height", "400"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 curves from 3 runs"));
    let image = image::open(&png).expect("a readable PNG").to_rgb8();
    assert_eq!(image.dimensions(), (640, 400));
    // Two series colours besides the white background, black text and grey grid: the plot
    // area is not blank.
    let coloured =
        image.pixels().filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 60).count();
    assert!(coloured > 500, "only {coloured} coloured pixels");

    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--metric", "return"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg")
            && text.contains("pass/PFS mappo (2 seeds)")
            && text.contains("evaluation return")
    );

    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "length"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("evaluation length"));
    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "vr_ls"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("no column `eval/vr_ls`"));

    // A train.csv column, one point per iteration.
    for (k, seed) in ["mappo/seed0", "mappo/seed1", "eva-gen/seed0"].iter().enumerate() {
        let log = format!("env_steps,iteration,loss/entropy\n1000,1,1.{k}\n2000,2,0.{k}\n");
        std::fs::write(runs.join("pass/PFS").join(seed).join("train.csv"), log).unwrap();
    }
    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "loss/entropy"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("training loss/entropy (per iteration)"));
    // A column some methods never log (an exploration bonus's term): their groups are left out
    // of the plot and its legend, with a note; none with values at all is an error.
    for (k, seed) in ["mappo/seed0", "mappo/seed1", "eva-gen/seed0"].iter().enumerate() {
        let novelty = if seed.starts_with("mappo") { format!("0.{k}") } else { String::new() };
        let log = format!("env_steps,iteration,reward/novelty\n1000,1,{novelty}\n2000,2,{novelty}\n");
        std::fs::write(runs.join("pass/PFS").join(seed).join("train.csv"), log).unwrap();
    }
    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "reward/novelty"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 curve from 3 runs"));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("pass/PFS eva-gen: its runs have no `reward/novelty` values")
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("pass/PFS mappo (2 seeds)") && !text.contains("pass/PFS eva-gen"));
    for seed in ["mappo/seed0", "mappo/seed1"] {
        std::fs::write(
            runs.join("pass/PFS").join(seed).join("train.csv"),
            "env_steps,iteration,reward/novelty\n1000,1,\n",
        )
        .unwrap();
    }
    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "reward/novelty"]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("no run under the given directories has values")
    );
    for (k, seed) in ["mappo/seed0", "mappo/seed1", "eva-gen/seed0"].iter().enumerate() {
        let log = format!("env_steps,iteration,loss/entropy\n1000,1,1.{k}\n2000,2,0.{k}\n");
        std::fs::write(runs.join("pass/PFS").join(seed).join("train.csv"), log).unwrap();
    }
    let out = plot(&[runs_arg, "--out", svg.to_str().unwrap(), "--column", "loss/valeu"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("train.csv") && err.contains("no column `loss/valeu`"),
        "{err}"
    );

    let out = plot(&[runs_arg, "--out", root.join("x.jpg").to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains(".png or an .svg"));
    std::fs::create_dir_all(root.join("empty")).unwrap();
    let out = plot(&[root.join("empty").to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("no run directories"));
    std::fs::remove_dir_all(&root).unwrap();
}
