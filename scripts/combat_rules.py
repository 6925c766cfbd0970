#!/usr/bin/env python3
"""Scripted-policy statistics of the combat maps under SMAClite's rules (results/combat_rules.md).

Plays every policy (random and the four scripts) on 2m_vs_1z, 3m, 8m and 2s3z (CBC) for EPISODES
fixed-seed episodes with `evagen baseline` under SMAClite's enemy (`combat.enemy_ai=attack_move`,
what the presets play on every map but 2m_vs_1z), and on 2m_vs_1z also under the presets' default
there (`auto` = `retarget`, a zealot that turns on its attacker), and prints one Markdown table of
win rate, episode length, allies alive and enemies killed (mean ± std over the episodes).

    python3 scripts/combat_rules.py [--evagen target/release/evagen] [--episodes 200]
"""

import argparse
import subprocess

MAPS = ["2m_vs_1z/CBC", "3m/CBC", "8m/CBC", "2s3z/CBC"]
SCRIPTS = ["kite", "focus_fire", "attack_nearest", "stand_still"]
# (label, maps, extra flags)
RULES = [
    ("SMAClite (attack_move)", MAPS, ["--set", "combat.enemy_ai=attack_move"]),
    ("preset default (retarget)", ["2m_vs_1z/CBC"], []),
]
COLUMNS = ["success %", "length", "allies_alive", "enemies_killed"]


def baseline(evagen, episodes, maps, policy, script, rules):
    """{map: {column: cell}} of one `evagen baseline` call."""
    cmd = [evagen, "baseline", *maps, "--policy", policy, "--episodes", str(episodes)]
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
    print("| map | policy | enemy | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for policy, script in [("random", "kite")] + [("scripted", s) for s in SCRIPTS]:
        label = "random" if policy == "random" else script
        runs = [(r, baseline(args.evagen, args.episodes, maps, policy, script, flags)) for r, maps, flags in RULES]
        for m in MAPS:
            for rules, tables in runs:
                if m in tables:
                    cells = [tables[m][c] for c in COLUMNS]
                    print(f"| {m} | {label} | {rules} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
