"""``python -m evagen.bench``: throughput of random legal play from Python beside the native
figure of ``evagen bench env`` on the same envs, in the same sitting.

For each env: ``evagen bench env NAME --envs E --steps S --repeat R --json`` (the CLI binary,
Rust stepping and Rust's random legal actions), then the same from Python: a ``VecEnv`` of E
envs whose random legal actions are drawn each step (a) with numpy from its masks (argmax of
uniform noise over the legal actions) and (b) by ``VecEnv.sample_actions()`` (the Rust sampler
of ``evagen bench env``), the drawing included in the time. Then ``ParallelEnv`` env-steps/s on
one env, its actions drawn the same two ways (numpy from the ``infos`` masks; its
``sample_actions()``). Medians over R repeats after a warm-up of a tenth of the steps; Markdown
on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import numpy as np

import evagen

DEFAULT_NAMES = ["pass/TCB", "3m/FULL", "urban/base"]


def find_cli(given: str | None) -> str | None:
    """The `evagen` binary: `given`, $EVAGEN_BIN, the workspace's target/release, or PATH."""
    for candidate in (given, os.environ.get("EVAGEN_BIN")):
        if candidate:
            return candidate
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        built = parent / "target" / "release" / "evagen"
        if built.is_file():
            return str(built)
    return shutil.which("evagen")


def native(cli: str, name: str, envs: int, steps: int, repeat: int) -> float:
    """Median agent-steps/s of `evagen bench env`."""
    cmd = [cli, "bench", "env", name, "--envs", str(envs), "--steps", str(steps), "--repeat", str(repeat), "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["agent_steps_per_s"]


def random_legal(rng: np.random.Generator, mask: np.ndarray) -> np.ndarray:
    """A uniformly random legal action per row of the last axis of `mask`."""
    return np.argmax(rng.random(mask.shape, dtype=np.float32) * mask, axis=-1)


def vec_env(name: str, envs: int, steps: int, repeat: int, native_sampler: bool) -> float:
    """Median agent-steps/s of a Python `VecEnv` under random legal actions drawn with numpy or
    by its `sample_actions()`."""
    venv = evagen.VecEnv(name, envs, seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    mask = venv.action_mask

    def run(n: int) -> float:
        start = time.perf_counter()
        if native_sampler:
            for _ in range(n):
                venv.step(venv.sample_actions())
        else:
            for _ in range(n):
                venv.step(random_legal(rng, mask))
        return time.perf_counter() - start

    run(max(steps // 10, 1))
    rates = sorted(steps * envs * venv.n_agents / run(steps) for _ in range(repeat))
    return rates[len(rates) // 2]


def parallel_env(name: str, steps: int, repeat: int, native_sampler: bool) -> float:
    """Median env-steps/s of a `ParallelEnv` under random legal actions (numpy from the infos
    masks, or its `sample_actions()`), resets included."""
    env = evagen.ParallelEnv(name)
    agents = env.possible_agents
    rng = np.random.default_rng(0)

    def run(n: int) -> float:
        _, infos = env.reset(seed=0)
        start = time.perf_counter()
        for _ in range(n):
            if native_sampler:
                actions = env.sample_actions()
            else:
                chosen = random_legal(rng, np.stack([infos[a]["action_mask"] for a in agents]))
                actions = {a: chosen[i] for i, a in enumerate(agents)}
            _, _, _, _, infos = env.step(actions)
            if not env.agents:
                _, infos = env.reset()
        return time.perf_counter() - start

    run(max(steps // 10, 1))
    rates = sorted(steps / run(steps) for _ in range(repeat))
    return rates[len(rates) // 2]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m evagen.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="*", default=DEFAULT_NAMES, help="envs (default: %(default)s)")
    p.add_argument("--envs", type=int, default=64, help="VecEnv size E (default: %(default)s)")
    p.add_argument("--steps", type=int, default=20_000, help="vectorised steps per repeat (default: %(default)s)")
    p.add_argument("--repeat", type=int, default=3, help="timed repeats (default: %(default)s)")
    p.add_argument("--parallel", default="pass/TCB", help="ParallelEnv env (default: %(default)s)")
    p.add_argument("--parallel-steps", type=int, default=200_000, help="ParallelEnv steps per repeat (0: skip)")
    p.add_argument("--evagen", help="the evagen CLI binary (default: $EVAGEN_BIN, target/release/evagen, PATH)")
    args = p.parse_args(argv)
    cli = find_cli(args.evagen)
    if cli is None:
        print("no evagen binary: build it (cargo build --release -p evagen-cli) or pass --evagen", file=sys.stderr)
        return 2
    print(
        "| env | agents | E | `evagen bench env` agent-steps/s | `VecEnv`, numpy sampling | / native "
        "| `VecEnv`, `sample_actions()` | / native |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.names:
        rust = native(cli, name, args.envs, args.steps, args.repeat)
        numpy_drawn = vec_env(name, args.envs, args.steps, args.repeat, native_sampler=False)
        rust_drawn = vec_env(name, args.envs, args.steps, args.repeat, native_sampler=True)
        n = evagen.spec(name)["n_agents"]
        cells = [f"{rust / 1e6:.3f} M", f"{numpy_drawn / 1e6:.3f} M", f"{numpy_drawn / rust:.0%}"]
        cells += [f"{rust_drawn / 1e6:.3f} M", f"{rust_drawn / rust:.0%}"]
        print(f"| {name} | {n} | {args.envs} | " + " | ".join(cells) + " |", flush=True)
    if args.parallel_steps > 0:
        numpy_drawn = parallel_env(args.parallel, args.parallel_steps, args.repeat, native_sampler=False)
        rust_drawn = parallel_env(args.parallel, args.parallel_steps, args.repeat, native_sampler=True)
        print(
            f"\n`ParallelEnv` on {args.parallel}, env-steps/s (median of {args.repeat}): "
            f"{numpy_drawn / 1e3:.1f} k with numpy sampling, {rust_drawn / 1e3:.1f} k with `sample_actions()`"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
