//! `evagen baseline`: a row per policy with every metric, the same rows for the same seeds, and
//! clear refusals of bad input.

use std::process::{Command, Output};

fn baseline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_evagen")).arg("baseline").args(args).output().expect("evagen runs")
}

#[test]
fn prints_one_row_per_policy_reproducibly_and_refuses_bad_input() {
    let out = baseline(&["urban/base", "--episodes", "2", "--seed", "5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("2 episodes (seeds 5–6)") && text.contains("| vr_ls |"), "{text}");
    let rows: Vec<&str> =
        text.lines().filter(|l| l.starts_with("| random") || l.starts_with("| scripted")).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert_eq!(rows[0].matches('±').count(), 3 + 8, "success, return, length and 8 metrics: {}", rows[0]);
    let again = baseline(&["urban/base", "--episodes", "2", "--seed", "5"]);
    assert_eq!(String::from_utf8_lossy(&again.stdout), text, "same seeds, same rows");

    let out = baseline(&["urban/base", "--episodes", "0"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--episodes"));
    let out = baseline(&["urban/bsae"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("urban/base"));
}

#[test]
fn env_options_apply_to_the_envs_that_read_them_and_are_refused_elsewhere() {
    // 2m_vs_1z's presets use the kitable `retarget` AI; SMAClite's `attack_move` is not kited.
    let attack_move = ["2m_vs_1z/CBC", "--episodes", "3", "--set", "combat.enemy_ai=attack_move"];
    let out = baseline(&attack_move);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("`2m_vs_1z/CBC` --set combat.enemy_ai=attack_move, 3 episodes"), "{text}");
    let scripted_success = |text: &str| {
        let row = text.lines().find(|l| l.starts_with("| scripted")).expect("a scripted row");
        row.split('|').nth(2).expect("a success column").trim().to_string()
    };
    assert_eq!(scripted_success(&text), "0.000 ± 0.000", "{text}");
    let default = String::from_utf8_lossy(&baseline(&attack_move[..3]).stdout).to_string();
    assert_eq!(scripted_success(&default), "100.000 ± 0.000", "{default}");

    let out = baseline(&["urban/base", "--episodes", "1", "--set", "combat.enemy_ai=retarget"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("only combat envs read it, and urban/base is not one"),
        "{err}"
    );
    assert!(!err.contains("mappo"), "a command without a run names no algorithm: {err}");
}
