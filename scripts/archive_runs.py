#!/usr/bin/env python3
"""Archives finished run directories into results/raw/ with a provenance README each.

Usage:
  scripts/archive_runs.py SRC DEST DOC      copy every run under SRC (config.toml, eval.csv,
                                            meta.json, summary.json, train.csv gzipped) to DEST
  scripts/archive_runs.py --readme DIR DOC  rewrite the README of every archived run under DIR

The README names the command that wrote the files as anyone can rerun it: the release binary of
the run's build commit (`meta.json` `build_commit`) at `target/release/evagen`, and every resume.
DOC is the results file that summarises the runs.
"""
import gzip
import json
import os
import re
import shutil
import sys

FILES = ["config.toml", "eval.csv", "meta.json", "perf.csv", "summary.json"]


def runnable(command):
    """The command with its binary (a copied release binary) spelled as target/release/evagen and
    its run directories relative to the repository (`runs/...`)."""
    command = re.sub(r"^\S*evagen\S*", "target/release/evagen", command)
    return re.sub(r"(?<=\s)/\S*?/runs/", "runs/", command)


def readme(run, rel, doc):
    meta = json.load(open(os.path.join(run, "meta.json")))
    commit = meta["build_commit"][:7]
    lines = [
        f"# {rel}: provenance of the files in this folder",
        "",
        "`eval.csv`, `summary.json`, `meta.json`, `config.toml`, `perf.csv` and `train.csv` (gzipped as",
        "`train.csv.gz` where it is) were written by the `evagen` runner of these commands, run from",
        f"the repository root at commit {commit} (`meta.json` keeps the original command line):",
        "",
        "```sh",
        f"git checkout {commit} && cargo build --release",
        runnable(meta["command"]),
    ]
    for r in meta.get("resumes", []):
        lines.append(runnable(r["command"]) + f"    # resumed at {r['from_env_steps']} env steps, binary {r['build_commit'][:7]}")
    lines.append("```")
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
