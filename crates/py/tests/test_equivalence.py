"""Python ≡ Rust: `VecEnv` and `ParallelEnv` play the trajectories of Rust's own `VecEnv`
(`_native.rust_rollout`, random legal play entirely in Rust) bit for bit, with 1 and 2 stepping
threads; `VecEnv` equals E separate `ParallelEnv`s; `final_obs` is the observation of the step
that ended the episode."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PRESETS, same_bits

import evagen
from evagen import _native

E = 3
SEED = 7


def rollout(name: str) -> tuple[dict, int]:
    """A Rust reference trajectory long enough for every env to end at least one episode."""
    steps = evagen.spec(name)["episode_limit"] + 5
    return _native.rust_rollout(name, E, steps, seed=SEED, action_seed=11), steps


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("threads", [1, 2])
def test_vec_env_plays_the_rust_trajectory(name, threads):
    ref, steps = rollout(name)
    venv = evagen.VecEnv(name, E, seed=SEED, threads=threads)
    obs, _ = venv.reset()
    assert same_bits(obs, ref["obs"][0]) and same_bits(venv.state, ref["state"][0])
    ended = iter(ref["ended"])
    episodes = 0
    for t in range(steps):
        assert same_bits(venv.action_mask, ref["action_mask"][t]), t
        assert same_bits(venv.episode_seeds, ref["episode_seeds"][t]), t
        obs, reward, terminated, truncated, infos = venv.step(ref["actions"][t])
        assert same_bits(obs, ref["obs"][t + 1]), t
        assert same_bits(venv.state, ref["state"][t + 1]), t
        assert same_bits(reward, ref["reward"][t]), t
        assert same_bits(terminated, ref["terminated"][t]) and same_bits(truncated, ref["truncated"][t]), t
        done = terminated | truncated
        assert same_bits(infos["_final"], done) and same_bits(infos["_episode"], done)
        for k in np.flatnonzero(done):
            step, env, seed, length = next(ended)
            assert (step, env) == (t, k)
            ep = infos["episode"]
            assert (ep["seed"][k], ep["length"][k]) == (seed, length)
            assert ep["success"][k] == ref["success"][episodes]
            assert same_bits(ep["return"][k], ref["return"][episodes])
            for j, metric in enumerate(venv.metric_names):
                assert same_bits(ep[metric][k], ref["metrics"][episodes, j]), metric
            assert same_bits(infos["final_obs"][k], ref["final_obs"][t, k])
            assert same_bits(infos["final_state"][k], ref["final_state"][t, k])
            episodes += 1
        assert not infos["episode"]["length"][~done].any(), "episode fields are zero where no episode ended"
    assert episodes == len(ref["ended"]) >= E


@pytest.mark.parametrize("name", PRESETS)
def test_vec_env_equals_separate_parallel_envs(name):
    ref, steps = rollout(name)
    venv = evagen.VecEnv(name, E, seed=SEED, copy=True)
    envs = [evagen.ParallelEnv(name) for _ in range(E)]
    agents = envs[0].possible_agents
    last = []
    for k, env in enumerate(envs):
        obs, infos = env.reset(seed=int(venv.episode_seeds[k]))
        assert env.episode_seed == venv.episode_seeds[k]
        assert same_bits(np.stack([obs[a] for a in agents]), venv.obs[k])
        assert same_bits(np.stack([infos[a]["action_mask"] for a in agents]), venv.action_mask[k].astype(np.int8))
        last.append(obs)
    ended = 0
    for t in range(steps):
        actions = ref["actions"][t]
        _, reward, terminated, truncated, infos = venv.step(actions)
        for k, env in enumerate(envs):
            obs, rewards, terms, truncs, env_infos = env.step({a: actions[k, i] for i, a in enumerate(agents)})
            stacked = np.stack([obs[a] for a in agents])
            assert all(r == reward[k] for r in rewards.values()), (t, k)
            assert all(v == terminated[k] for v in terms.values()) and all(v == truncated[k] for v in truncs.values())
            assert same_bits(env.state(), infos["final_state"][k] if infos["_final"][k] else venv.state[k])
            if infos["_final"][k]:
                # The observation of the ending step is the VecEnv's final_obs.
                assert same_bits(stacked, infos["final_obs"][k]), (t, k)
                m = env.episode_metrics
                ep = infos["episode"]
                assert (m["success"], m["length"]) == (ep["success"][k], ep["length"][k])
                assert same_bits(np.float32(m["return"]), ep["return"][k])
                assert all(same_bits(np.float32(m[n]), ep[n][k]) for n in venv.metric_names)
                assert env.agents == [] and env.episode_seed == ep["seed"][k]
                obs, env_infos = env.reset(seed=int(venv.episode_seeds[k]))
                stacked = np.stack([obs[a] for a in agents])
                ended += 1
            assert same_bits(stacked, venv.obs[k]), (t, k)
            assert same_bits(np.stack([env_infos[a]["action_mask"] for a in agents]), venv.action_mask[k].astype(np.int8))
    assert ended >= E


def test_copy_false_returns_read_only_views_that_the_next_step_overwrites():
    venv = evagen.VecEnv("3m/FULL", 2, seed=1)
    obs, _ = venv.reset()
    before = obs.copy()
    assert not obs.flags.writeable
    with pytest.raises(ValueError):
        obs[0, 0, 0] = 1.0
    for _ in range(5):
        venv.step(venv.action_mask.argmax(-1))
    assert not np.array_equal(obs, before), "a view shows the newest observation"
    copied = evagen.VecEnv("3m/FULL", 2, seed=1, copy=True)
    first, _ = copied.reset()
    copied.step(copied.action_mask.argmax(-1))
    assert same_bits(first, before) and first.flags.writeable


def test_reset_with_a_seed_replays_and_without_continues():
    venv = evagen.VecEnv("pass/TCB", 2, seed=3, copy=True)
    first, _ = venv.reset()
    seeds = venv.episode_seeds
    assert same_bits(venv.reset(seed=3)[0], first), "reset(seed) is a fresh VecEnv of that seed"
    assert same_bits(venv.episode_seeds, seeds)
    venv.reset()
    assert not np.array_equal(venv.episode_seeds, seeds), "reset() plays each env's next episode"
    other = evagen.VecEnv("pass/TCB", 2, seed=4, copy=True)
    assert not np.array_equal(other.episode_seeds, seeds)


def test_parallel_env_reset_without_a_seed_follows_the_last_seed():
    a, b = evagen.ParallelEnv("3m/FULL"), evagen.ParallelEnv("3m/FULL")
    a.reset(seed=5)
    b.reset(seed=5)
    a.reset()
    b.reset()
    assert a.episode_seed == b.episode_seed != 5
    fresh = evagen.ParallelEnv("3m/FULL")
    fresh.reset()
    unseeded = fresh.episode_seed
    fresh.reset(seed=0)
    fresh.reset()
    assert fresh.episode_seed == unseeded, "an env never seeded follows seed 0's stream"


def test_sampled_actions_are_legal_and_seeded():
    venv = evagen.VecEnv("3m/FULL", 4, seed=2)
    again = evagen.VecEnv("3m/FULL", 4, seed=2)
    for _ in range(80):
        actions = venv.sample_actions()
        assert same_bits(actions, again.sample_actions()) and actions.shape == (4, 3)
        assert np.take_along_axis(venv.action_mask, actions[..., None], -1).all()
        venv.step(actions)
        again.step(actions)
    assert venv.illegal_actions == 0
    env, twin = evagen.ParallelEnv("2m_vs_1z/CBC"), evagen.ParallelEnv("2m_vs_1z/CBC")
    _, infos = env.reset(seed=3)
    twin.reset(seed=3)
    while env.agents:
        actions = env.sample_actions()
        assert actions == twin.sample_actions()
        assert all(infos[a]["action_mask"][u] == 1 for a, u in actions.items())
        _, _, _, _, infos = env.step(actions)
        twin.step(actions)
    assert env.illegal_actions == 0
