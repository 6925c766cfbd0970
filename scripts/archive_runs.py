#!/usr/bin/env python3
"""Archives finished run directories into results/raw/ with a provenance README each.

Usage:
  scripts/archive_runs.py SRC DEST DOC      copy every run under SRC (config.toml, eval.csv, eval_episodes.csv,
                                            meta.json, summary.json, train.csv gzipped) to DEST
  scripts/archive_runs.py --readme DIR DOC  rewrite the README of every archived run under DIR
  scripts/archive_runs.py --readme-all      rewrite every README this script wrote under
                                            results/raw, each keeping the results file it names,
                                            and add provenance to every older summary and eval.csv there

The README names the command that wrote the files as anyone can rerun it: the release binary of
the run's build commit (`meta.json` `build_commit`) at `target/release/evagen`, and every resume.
DOC is the results file that summarises the runs. Summaries written before the runner recorded
their provenance get `command`, `build_commit` (of the process that finished the run, from
`meta.json`) and `budget_env_steps` (from `config.toml`) added, and older `eval.csv`,
`eval_episodes.csv` and `perf.csv` files their first line `# written by: COMMAND (evagen build
COMMIT)`, as the runner now writes them.
"""
import gzip
import json
import os
import re
import shutil
import sys

FILES = ["config.toml", "eval.csv", "eval_episodes.csv", "meta.json", "perf.csv", "summary.json"]


def runnable(command):
    """The command with its binary (a copied release binary) spelled as target/release/evagen and
    its run directories relative to the repository (`runs/...`)."""
    command = re.sub(r"^\S*evagen\S*", "target/release/evagen", command)
    return re.sub(r"(?<=\s)/\S*?/runs/", "runs/", command)


def retarget(command, root):
    """`command` with its `--out` (train) pointing at the archive `root`, so it writes this folder."""
    if re.search(r"\s--out\s", command):
        return re.sub(r"(\s--out\s+)\S+", lambda m: m.group(1) + root, command)
    return command


COMBAT_MAPS = ("2m_vs_1z/", "3m/", "8m/")
DEFAULT_RULES = {"collisions": "orca", "enemy_ai": "auto"}


def env_options(summary, config):
    """What the runner writes as `env_options` for this run: the combat rules of `config.toml` that
    are not the defaults (`collisions=push, enemy_ai=retarget`), or None."""
    if not summary["env"].startswith(COMBAT_MAPS):
        return None
    table = re.search(r"^\[combat\]\n((?:\w+ = .*\n?)*)", config, re.M)
    rules = dict(re.findall(r'^(\w+) = "(\w+)"', table.group(1), re.M)) if table else {}
    parts = [f"{k}={rules[k]}" for k in DEFAULT_RULES if rules.get(k, DEFAULT_RULES[k]) != DEFAULT_RULES[k]]
    return ", ".join(parts) or None


def backfill_summary(run, meta):
    """Adds the runner's provenance fields to an older `summary.json` (its other fields kept)."""
    path = os.path.join(run, "summary.json")
    summary = json.load(open(path))
    if "command" in summary and "env_options" in summary:
        return
    config = open(os.path.join(run, "config.toml")).read()
    last = (meta.get("resumes") or [meta])[-1]
    steps = re.search(r"^steps\s*=\s*(\d+)", config, re.M)
    added = {  # each after the field the runner writes it after; a field already there is kept
        "env": {"env_options": env_options(summary, config)},
        "seed": {
            "budget_env_steps": int(steps.group(1)),
            "command": last["command"],
            "build_commit": last.get("build_commit", meta["build_commit"]),
        },
    }
    new = [k for fields in added.values() for k in fields]
    out = {}
    for k, v in summary.items():
        if k not in new:
            out[k] = v
            out |= {n: summary.get(n, d) for n, d in added.get(k, {}).items()}
    summary = out
    with open(path, "w") as f:
        json.dump(summary, f, indent=2)


def backfill_provenance(run, meta):
    """Puts the provenance line the runner now writes first in an older run's `eval.csv`,
    `eval_episodes.csv` and `perf.csv` (with the resumes, which the runner leaves to `meta.json`)."""
    by = lambda m: f"{m['command']} (evagen build {m.get('build_commit') or meta['build_commit']})"
    line = "# written by: " + by(meta) + "".join("; resumed by: " + by(r) for r in meta.get("resumes", []))
    for name in ["eval.csv", "eval_episodes.csv", "perf.csv"]:
        path = os.path.join(run, name)
        if not os.path.exists(path):
            continue
        text = open(path).read()
        if not text.startswith("#"):
            open(path, "w").write(line + "\n" + text)


def readme(run, rel, doc):
    meta = json.load(open(os.path.join(run, "meta.json")))
    backfill_summary(run, meta)
    backfill_provenance(run, meta)
    commit = meta["build_commit"][:7]
    root = os.path.normpath(os.path.join(run, *[".."] * 4))  # <root>/<task>/<preset>/<label>/seed<k>
    files = [f for f in FILES + ["train.csv.gz"] if os.path.exists(os.path.join(run, f))]
    command = retarget(runnable(meta["command"]), root)
    lines = [
        f"# {rel}: provenance of the files in this folder",
        "",
        f"Every file here ({', '.join('`' + f + '`' for f in files)}) was written by the `evagen`",
        f"runner of the command below, run from the repository root with the release binary of commit",
        f"{commit} (`meta.json` keeps the original command line, which wrote to a scratch `runs/`",
        *(
            [
                "directory: the sweep file's `out`, copied here with `train.csv` gzipped; the sweep file is read",
                "when a run starts, and later commits may have added envs to it, so `config.toml` here is what",
                "this run resolved and `train --config` below reruns exactly it):",
            ]
            if " sweep run " in command
            else ["directory; with `--out` as below it writes this folder, `train.csv` ungzipped):"]
        ),
        "",
        "```sh",
        f"git checkout {commit} && cargo build --release",
        command,
    ]
    for r in meta.get("resumes", []):
        resumed = runnable(r["command"]).replace(re.search(r"--resume\s+(\S+)", runnable(r["command"])).group(1), run) if "--resume" in r["command"] else runnable(r["command"])
        lines.append(resumed + f"    # resumed at {r['from_env_steps']} env steps, binary {r.get('build_commit', meta['build_commit'])[:7]}")
    lines += [
        "```",
        "",
        "The same run from the resolved config kept here (into a fresh root):",
        "",
        "```sh",
        f"target/release/evagen train --config {run}/config.toml --out <fresh root>",
        "```",
    ]
    if meta.get("git_commit"):
        state = "dirty" if meta.get("git_dirty") else "clean"
        lines += ["", f"The launching checkout was at {meta['git_commit'][:7]} ({state})."]
    lines += ["", f"Summarised in `{doc}`; checkpoints and `metrics.jsonl` are not kept.", ""]
    open(os.path.join(run, "README.md"), "w").write("\n".join(lines))


def runs(root):
    for d, _, files in sorted(os.walk(root)):
        if "summary.json" in files and "meta.json" in files:
            yield d


def main(argv):
    if argv == ["--readme-all"]:
        for run in runs("results/raw"):
            meta = json.load(open(os.path.join(run, "meta.json")))
            backfill_summary(run, meta)
            backfill_provenance(run, meta)
            old = open(os.path.join(run, "README.md")).read() if os.path.exists(os.path.join(run, "README.md")) else ""
            named = re.search(r"Summarised in `([^`]+)`", old)
            if named:  # a README this script wrote (hand-written ones are left as they are)
                readme(run, os.path.relpath(run, "results/raw"), named.group(1))
        return
    if len(argv) == 3 and argv[0] == "--readme":
        for run in runs(argv[1]):
            readme(run, os.path.relpath(run, "results/raw"), argv[2])
        return
    if len(argv) != 3:
        sys.exit(__doc__)
    src, dest, doc = argv
    for run in runs(src):
        out = os.path.join(dest, os.path.relpath(run, src))
        os.makedirs(out, exist_ok=True)
        for f in FILES:
            shutil.copy(os.path.join(run, f), out)
        with open(os.path.join(run, "train.csv"), "rb") as a, gzip.GzipFile(os.path.join(out, "train.csv.gz"), "wb", mtime=0) as b:
            b.write(a.read())
        readme(out, os.path.relpath(out, "results/raw"), doc)


if __name__ == "__main__":
    main(sys.argv[1:])
