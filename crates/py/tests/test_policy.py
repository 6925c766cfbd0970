"""`Policy.load` on short runs trained here by the CLI (MLP, GRU, EVA-Gen, CMiMC, ExplabOff)
reproduces `evagen eval`'s results on the same seeds, through `ParallelEnv` and `VecEnv`; a
missing or corrupt run is a clear error."""

from __future__ import annotations

import json
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import evagen

#: kind → (algorithm, env, extra `--set`s). UAV-MEC's arrivals, dense-reward combat and coins
#: make episodes' returns differ, so equal means are no accident of all-zero returns; EVA-Gen acts
#: on sampled beliefs, so its results depend on the evaluation's noise stream too.
RUNS = {
    "mlp": ("mappo", "urban/base", []),
    "gru": ("mappo", "pass/VMD", ["network.gru=true"]),
    "eva-gen": ("eva-gen", "pass/VMD", ["eva.belief=sample"]),
    "cmimc": ("cmimc", "3m/dense", []),
    "explaboff": ("explaboff", "urban/base", []),
}
EPISODES = 6
SMALL = ["n_envs=4", "rollout_len=50", "ppo.epochs=2", "eval_episodes=2", "eval_interval=1000000"]


@pytest.fixture(scope="session")
def trained(tmp_path_factory, evagen_cli):
    """A function that trains (once) the run of a kind and returns its directory."""
    root = tmp_path_factory.mktemp("runs")
    done: dict[str, pathlib.Path] = {}

    def get(kind: str) -> pathlib.Path:
        if kind not in done:
            algo, env, extra = RUNS[kind]
            sets = [a for s in SMALL + ["checkpoint_interval=1000"] + extra for a in ("--set", s)]
            out = root / kind
            cmd = [evagen_cli, "train", "--env", env, "--algo", algo, "--seed", "3", "--steps", "2000"]
            subprocess.run([*cmd, "--out", str(out), "--quiet", *sets], check=True, capture_output=True)
            (summary,) = out.glob("**/summary.json")
            done[kind] = summary.parent
        return done[kind]

    return get


def cli_eval(cli: str, run: pathlib.Path, *args: str) -> dict:
    out = subprocess.run([cli, "eval", "--run", str(run), "--json", *args], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["eval"]


def play_parallel(policy: evagen.Policy, episodes: int, deterministic: bool = True, seed=None) -> list[dict]:
    """`evagen eval`'s episodes (those of `seed` instead of the eval seed if given) played
    through separate ParallelEnvs, the policy acting on all of them as one batch (an ended env's
    rows keep its last observation until all end)."""
    seed = policy.eval_seed if seed is None else seed
    venv = evagen.VecEnv(policy.env, episodes, seed=seed, options=policy.env_options)
    envs = [evagen.ParallelEnv(policy.env, options=policy.env_options) for _ in range(episodes)]
    agents = envs[0].possible_agents
    stack = lambda d, key=None: np.stack([d[a] if key is None else d[a][key] for a in agents])  # noqa: E731
    obs, masks = [], []
    for env, seed in zip(envs, venv.episode_seeds):
        o, infos = env.reset(seed=int(seed))
        obs.append(stack(o))
        masks.append(stack(infos, "action_mask"))
    results: list[dict | None] = [None] * episodes
    policy.reset()
    while any(r is None for r in results):
        actions = policy.act(np.stack(obs), np.stack(masks), deterministic=deterministic)
        for k, env in enumerate(envs):
            if results[k] is None:
                o, _, _, _, infos = env.step({a: actions[k, i] for i, a in enumerate(agents)})
                obs[k], masks[k] = stack(o), stack(infos, "action_mask")
                if not env.agents:
                    results[k] = env.episode_metrics
    return results


def play_vec(policy: evagen.Policy, episodes: int) -> list[dict]:
    """`evagen eval`'s loop itself: one VecEnv of the eval seed, auto-reset, episode starts."""
    venv = evagen.VecEnv(policy.env, episodes, seed=policy.eval_seed, options=policy.env_options)
    obs, _ = venv.reset()
    results: list[dict | None] = [None] * episodes
    policy.reset()
    starts = None
    while any(r is None for r in results):
        obs, _, terminated, truncated, infos = venv.step(policy.act(obs, venv.action_mask, episode_start=starts))
        starts = terminated | truncated
        for k in np.flatnonzero(infos["_episode"]):
            if results[k] is None:
                results[k] = {key: values[k].item() for key, values in infos["episode"].items()}
    return results


def mean_f32(values) -> np.float32:
    """The mean as Rust's EpisodeSummary computes it: an f32 sum in order, divided in f32."""
    total = np.float32(0)
    for v in values:
        total = np.float32(total + np.float32(v))
    return np.float32(total / np.float32(len(values)))


def assert_same_as_cli(results: list[dict], e: dict):
    assert e["episodes"] == len(results)
    assert np.float32(e["success_rate"]) == mean_f32([float(r["success"]) for r in results])
    assert np.float32(e["mean_return"]) == mean_f32([r["return"] for r in results])
    assert np.float32(e["mean_length"]) == mean_f32([r["length"] for r in results])
    for name, value in e["metrics"].items():
        assert np.float32(value) == mean_f32([r[name] for r in results]), name


@pytest.mark.parametrize("kind", list(RUNS))
def test_policy_reproduces_evagen_eval(kind, trained, evagen_cli):
    run = trained(kind)
    policy = evagen.Policy.load(run)
    algo, env, _ = RUNS[kind]
    assert (policy.algo, policy.env, policy.env_steps, policy.seed) == (algo, env, 2000, 3)
    parallel = play_parallel(policy, EPISODES)
    vec = play_vec(policy, EPISODES)
    for p, v in zip(parallel, vec):
        assert p["success"] == v["success"] and p["length"] == v["length"]
        assert np.float32(p["return"]) == np.float32(v["return"])
    assert len({r["return"] for r in parallel}) > 1, "episodes differ, so equal results mean something"
    other = play_parallel(policy, EPISODES, seed=policy.eval_seed + 1)
    assert [r["return"] for r in other] != [r["return"] for r in parallel], "other seeds, other results"
    assert_same_as_cli(parallel, cli_eval(evagen_cli, run, "--episodes", str(EPISODES)))


def test_an_earlier_checkpoint_and_sampled_actions(trained, evagen_cli):
    run = trained("eva-gen")
    early = evagen.Policy.load(run, checkpoint=1000)
    assert early.env_steps == 1000
    assert_same_as_cli(play_parallel(early, 4), cli_eval(evagen_cli, run, "--episodes", "4", "--checkpoint", "1000"))
    sampled = play_parallel(evagen.Policy.load(run), 4, deterministic=False)
    assert_same_as_cli(sampled, cli_eval(evagen_cli, run, "--episodes", "4", "--sample"))


def test_policy_refuses_bad_runs_and_batches(trained, tmp_path):
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        evagen.Policy.load(tmp_path / "nowhere")
    run = trained("mlp")
    with pytest.raises(ValueError, match=r"no checkpoint at that step; it has: 0, 1000, 2000"):
        evagen.Policy.load(run, checkpoint=1500)
    empty = tmp_path / "empty"
    shutil.copytree(run, empty)
    shutil.rmtree(empty / "checkpoints")
    (empty / "checkpoints").mkdir()
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        evagen.Policy.load(empty)
    corrupt = tmp_path / "corrupt"
    shutil.copytree(run, corrupt)
    for ckpt in (corrupt / "checkpoints").glob("*.ckpt"):
        ckpt.write_bytes(ckpt.read_bytes()[:100])
    with pytest.raises(ValueError, match="checkpoint"):
        evagen.Policy.load(corrupt)
    (corrupt / "config.toml").write_text("algo = 'mappo'\nbogus = 1\n")
    with pytest.raises(ValueError, match="bogus"):
        evagen.Policy.load(corrupt)

    policy = evagen.Policy.load(run)
    n, od, a = policy.spec["n_agents"], policy.spec["obs_dim"], policy.spec["n_actions"]
    obs, mask = np.zeros((2, n, od), np.float32), np.ones((2, n, a), bool)
    assert policy.act(obs, mask).shape == (2, n) and policy.act(obs, mask).dtype == np.int64
    with pytest.raises(ValueError, match=rf"obs must have shape \[2, {n}, {od}\], got \[2, {n}, {od + 1}\]"):
        policy.act(np.zeros((2, n, od + 1), np.float32), mask)
    with pytest.raises(ValueError, match="action_mask must have shape"):
        policy.act(obs, mask[:, :, 1:])
    with pytest.raises(ValueError, match="acts for 2; reset it"):
        policy.act(obs[:1], mask[:1])
    with pytest.raises(ValueError, match="agent 1 of env 0 has no legal action"):
        policy.act(obs, np.where(np.arange(n)[None, :, None] == 1, False, mask))
    with pytest.raises(ValueError, match="episode starts"):
        policy.act(obs, mask, episode_start=np.zeros(3, bool))
    with pytest.raises(TypeError, match="action_mask"):
        policy.act(obs, mask.astype(np.float32))
    policy.reset()
    assert policy.act(obs[:1], mask[:1].astype(np.int8)).shape == (1, n)
