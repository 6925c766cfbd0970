"""PettingZoo's own API, seed and state tests and SuperSuit's vector wrappers (the CleanRL route)
on a preset of every suite and stressor kind; rendering, pickling, the illegal-action rule and
SMAC's methods."""

from __future__ import annotations

import pickle

import cloudpickle
import numpy as np
import pytest
import supersuit as ss
from conftest import PRESETS, same_bits
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, state_test
from pettingzoo.utils.conversions import parallel_to_aec

import evagen


@pytest.mark.parametrize("name", PRESETS)
def test_parallel_api(name):
    parallel_api_test(evagen.ParallelEnv(name), num_cycles=400)


@pytest.mark.parametrize("name", PRESETS)
def test_parallel_seed(name):
    parallel_seed_test(lambda: evagen.ParallelEnv(name), num_cycles=200)


@pytest.mark.parametrize("name", PRESETS)
def test_aec_api(name):
    api_test(parallel_to_aec(evagen.ParallelEnv(name)), num_cycles=200)


@pytest.mark.parametrize("name", PRESETS)
def test_state(name):
    state_test(parallel_to_aec(evagen.ParallelEnv(name)), evagen.ParallelEnv(name), num_cycles=50)


def supersuit_rollout(name: str, steps: int) -> list[tuple]:
    """`steps` steps of SuperSuit's agents-as-envs vector env over two copies of `name`."""
    vec = ss.pettingzoo_env_to_vec_env_v1(evagen.ParallelEnv(name))
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="gymnasium")
    obs, _ = vec.reset(seed=3)
    rng = np.random.default_rng(0)
    record = [(obs.copy(),)]
    for _ in range(steps):
        obs, rewards, terms, truncs, infos = vec.step(rng.integers(0, vec.action_space.n, vec.num_envs))
        record.append((obs.copy(), rewards.copy(), terms.copy(), truncs.copy()))
    vec.close()
    return record


@pytest.mark.parametrize("name", ["pass/TCB", "3m/FULL", "urban/base"])
def test_supersuit_vector_env(name):
    spec = evagen.spec(name)
    steps = spec["episode_limit"] + 10
    record = supersuit_rollout(name, steps)
    n = spec["n_agents"]
    assert record[0][0].shape == (2 * n, spec["obs_dim"]) and record[0][0].dtype == np.float32
    ends = 0
    for _, rewards, terms, truncs in record[1:]:
        for copy in range(2):
            rows = slice(copy * n, (copy + 1) * n)
            assert len(set(rewards[rows])) == 1, "every agent of a copy gets the team reward"
            assert len(set(terms[rows] | truncs[rows])) == 1, "the agents of a copy end together"
        ends += int((terms | truncs).sum())
    assert ends >= 2 * n, "both copies ended an episode and were reset"
    again = supersuit_rollout(name, steps)
    assert all(all(same_bits(x, y) for x, y in zip(a, b)) for a, b in zip(record, again)), "seeded: reproducible"


@pytest.mark.parametrize("name", ["pass/TCB", "3m/FULL", "urban/base"])
def test_render_rgb_array(name):
    env = evagen.ParallelEnv(name, render_mode="rgb_array")
    env.reset(seed=1)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 50 and frame.shape[1] > 50 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 2
    quiet = evagen.ParallelEnv(name)
    quiet.reset(seed=1)
    assert quiet.render() is None


@pytest.mark.parametrize("dump", [pickle.dumps, cloudpickle.dumps])
def test_pickled_env_continues_the_same_episode(dump):
    env = evagen.ParallelEnv("3m/FULL")
    fresh = pickle.loads(dump(env))
    assert fresh.agents == [] and fresh.possible_agents == env.possible_agents
    env.reset(seed=9)
    rng = np.random.default_rng(1)
    play = lambda e: e.step({a: int(rng.integers(e.get_total_actions())) for a in e.agents})  # noqa: E731
    for _ in range(6):
        play(env)
    copy = pickle.loads(dump(env))
    assert copy.illegal_actions == env.illegal_actions > 0
    assert same_bits(copy.state(), env.state()) and copy.episode_seed == env.episode_seed
    while env.agents:
        actions = {a: int(rng.integers(env.get_total_actions())) for a in env.agents}
        a, b = env.step(actions), copy.step(actions)
        assert all(same_bits(np.stack(list(x.values())), np.stack(list(y.values()))) for x, y in zip(a[:4], b[:4]))
        assert same_bits(copy.state(), env.state())
    assert copy.agents == [] and copy.episode_metrics == env.episode_metrics
    env.reset()
    copy.reset()
    assert env.episode_seed == copy.episode_seed, "the seed stream survives pickling"


def test_an_illegal_action_is_replaced_by_the_lowest_legal_one():
    # At the start of 3m no enemy is in range: attacks are illegal, and the lowest legal action
    # of a living marine is stop (1).
    a, b = evagen.ParallelEnv("3m/CBC"), evagen.ParallelEnv("3m/CBC")
    _, infos = a.reset(seed=2)
    b.reset(seed=2)
    mask = infos["agent_0"]["action_mask"]
    attack = int(np.flatnonzero(mask == 0)[-1])
    assert mask[1] == 1 and mask[0] == 0 and attack >= 6
    ra = a.step(dict.fromkeys(a.agents, attack))
    rb = b.step(dict.fromkeys(b.agents, 1))
    assert same_bits(a.state(), b.state()) and ra[1] == rb[1]
    assert (a.illegal_actions, b.illegal_actions) == (3, 0)
    venv = evagen.VecEnv("3m/CBC", 1, seed=0)
    venv.step(np.full((1, 3), attack))
    assert venv.illegal_actions == 3


def test_smac_methods_describe_the_running_episode():
    env = evagen.ParallelEnv("8m/DEC-L")
    obs, infos = env.reset(seed=4)
    spec = evagen.spec("8m/DEC-L")
    assert env.get_env_info() == {
        "state_shape": spec["state_dim"],
        "obs_shape": spec["obs_dim"],
        "n_actions": spec["n_actions"],
        "n_agents": spec["n_agents"],
        "episode_limit": spec["episode_limit"],
    }
    for _ in range(3):
        obs, *_, infos = env.step({a: int(np.flatnonzero(infos[a]["action_mask"])[-1]) for a in env.agents})
    assert same_bits(np.stack(env.get_obs()), np.stack([obs[a] for a in env.possible_agents]))
    assert same_bits(np.stack(env.get_avail_actions()), np.stack([infos[a]["action_mask"] for a in env.possible_agents]))
    assert same_bits(env.get_obs_agent(2), obs["agent_2"]) and same_bits(env.get_state(), env.state())
    assert same_bits(env.get_avail_agent_actions(5), infos["agent_5"]["action_mask"])
    assert (env.get_obs_size(), env.get_state_size(), env.get_total_actions()) == (
        spec["obs_dim"],
        spec["state_dim"],
        spec["n_actions"],
    )
