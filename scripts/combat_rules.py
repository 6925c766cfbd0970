#!/usr/bin/env python3
"""Scripted-policy statistics of the combat maps under both rule sets (results/combat_rules.md).

Plays every policy (random and the four scripts) on 2m_vs_1z, 3m and 8m (CBC) for EPISODES
fixed-seed episodes with `evagen baseline`, under SMAClite's rules (the defaults) and this suite's
first rules (`combat.collisions=push`, `combat.enemy_ai=retarget`), and prints one Markdown table
of win rate, episode length, allies alive and enemies killed (mean ± std over the episodes).

    python3 scripts/combat_rules.py [--evagen target/release/evagen] [--episodes 200]
"""

import argparse
import subprocess

MAPS = ["2m_vs_1z/CBC", "3m/CBC", "8m/CBC"]
SCRIPTS = ["kite", "focus_fire", "attack_nearest", "stand_still"]
RULES = {
    "SMAClite (orca, auto)": [],
    "first (push, retarget)": ["--set", "combat.collisions=push", "--set", "combat.enemy_ai=retarget"],
}
COLUMNS = ["success %", "length", "allies_alive", "enemies_killed"]


def baseline(evagen, episodes, policy, script, rules):
    """{map: {column: cell}} of one `evagen baseline` call."""
    cmd = [evagen, "baseline", *MAPS, "--policy", policy, "--episodes", str(episodes)]
    cmd += ["--set", f"combat.script={script}"] + rules
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    tables, name, header = {}, None, None
    for line in out.splitlines():
        if line.startswith("`"):
            name = line.split("`")[1]
        elif line.startswith("| policy"):
            header = [c.strip() for c in line.strip("|").split("|")]
        elif line.startswith(f"| {policy}"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            tables[name] = dict(zip(header, cells))
    return tables


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evagen", default="target/release/evagen")
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args()
    print(f"{args.episodes} episodes per row (seeds 0–{args.episodes - 1}), CBC preset.\n")
    print("| map | policy | rules | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for policy, script in [("random", "kite")] + [("scripted", s) for s in SCRIPTS]:
        label = "random" if policy == "random" else script
        runs = {r: baseline(args.evagen, args.episodes, policy, script, flags) for r, flags in RULES.items()}
        for m in MAPS:
            for rules, tables in runs.items():
                cells = [tables[m][c] for c in COLUMNS]
                print(f"| {m} | {label} | {rules} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
