"""Bad input is a Python exception that names the problem: unknown names (with the nearest one),
unknown option keys and values, wrong shapes and dtypes, out-of-range actions and seeds."""

from __future__ import annotations

import numpy as np
import pytest

import evagen


def test_registry_lists_every_name_and_spec():
    names = evagen.names()
    assert {"pass/TCB", "3m/FULL", "urban/base", "dense/extreme"} <= set(names)
    spec = evagen.spec("3m/FULL")
    assert (spec["n_agents"], spec["n_actions"], spec["episode_limit"]) == (3, 6 + 3 + 10, 60)
    assert "allies_alive" in spec["metrics"]
    assert evagen.spec("urban/base")["metrics"][:2] == ["sr", "sr_ls"]


@pytest.mark.parametrize("make", [evagen.spec, evagen.ParallelEnv, lambda n: evagen.VecEnv(n, 2)])
def test_unknown_names_suggest_the_nearest(make):
    with pytest.raises(ValueError, match=r"unknown environment `pass/GDU` \(did you mean `pass/GUD`\?\)"):
        make("pass/GDU")


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"combat.colisions": "push"}, "unknown field `colisions`, expected one of `rules`, `collisions`"),
        ({"combat": {"collisions": "pushh"}}, "unknown variant `pushh`, expected `orca` or `push`"),
        ({"combatt.collisions": "push"}, "unknown field `combatt`, expected `combat`"),
        ({"combat": {"enemy_ai": 3}}, "invalid type: integer `3`"),
    ],
)
def test_bad_options_are_refused_with_the_valid_ones(options, message):
    for make in (lambda: evagen.VecEnv("3m/CBC", 1, options=options), lambda: evagen.ParallelEnv("3m/CBC", options=options)):
        with pytest.raises(ValueError, match=message):
            make()


def test_options_change_the_rules_and_must_be_a_dict():
    """2m_vs_1z's default enemy is `retarget`; SMAClite's `attack_move` plays other battles."""
    make = lambda options=None: evagen.VecEnv("2m_vs_1z/CBC", 4, seed=5, options=options, copy=True)
    retarget, attack_move, default = make({"combat.enemy_ai": "retarget"}), make({"combat": {"enemy_ai": "attack_move"}}), make()
    differ = False
    for _ in range(60):
        actions = default.sample_actions()
        a, b, c = retarget.step(actions)[0], attack_move.step(actions)[0], default.step(actions)[0]
        assert np.array_equal(a, c), "auto is retarget on 2m_vs_1z"
        differ |= not np.array_equal(a, b)
    assert differ, "the enemy's targeting changes the battle"
    with pytest.raises(ValueError, match="not simulated by this build"):
        evagen.VecEnv("3m/CBC", 1, options={"combat.collisions": "push"})
    with pytest.raises(TypeError, match="dict"):
        evagen.VecEnv("3m/CBC", 1, options="enemy_ai=retarget")
    with pytest.raises(TypeError, match="options"):
        evagen.ParallelEnv("3m/CBC", options={"combat": {"enemy_ai": object()}})


def test_vec_env_refuses_bad_sizes_seeds_actions():
    with pytest.raises(ValueError, match="num_envs"):
        evagen.VecEnv("pass/TCB", 0)
    with pytest.raises(ValueError, match="threads"):
        evagen.VecEnv("pass/TCB", 2, threads=0)
    with pytest.raises(ValueError, match="seed"):
        evagen.VecEnv("pass/TCB", 2, seed=-1)
    with pytest.raises(TypeError, match="seed"):
        evagen.VecEnv("pass/TCB", 2, seed=1.5)
    venv = evagen.VecEnv("3m/CBC", 2)
    with pytest.raises(ValueError, match=r"shape \(2, 3\) \(envs, agents\), got \[3, 2\]"):
        venv.step(np.zeros((3, 2), np.int64))
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        venv.step(np.zeros(6, np.int64))
    with pytest.raises(TypeError, match="integers"):
        venv.step(np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match=r"action 9 of agent 1 \(env 0\) is out of range: actions are 0..9"):
        venv.step(np.array([[1, 9, 1], [1, 1, 1]]))
    with pytest.raises(ValueError, match="action -1"):
        venv.step(np.array([[1, 1, 1], [1, 1, -1]], np.int8))
    for dtype in (np.int8, np.uint16, np.int32, np.uint64):
        venv.step(np.ones((2, 3), dtype))
    venv.step([[1, 1, 1], [1, 1, 1]])
    venv.step(np.ones((3, 2), np.int64).T)
    with pytest.raises(ValueError, match="fixed at construction"):
        venv.reset(options={"combat.enemy_ai": "retarget"})


def test_parallel_env_refuses_bad_actions_and_steps_out_of_turn():
    with pytest.raises(ValueError, match="render_mode"):
        evagen.ParallelEnv("pass/TCB", render_mode="human")
    env = evagen.ParallelEnv("2m_vs_1z/CBC")
    with pytest.raises(ValueError, match="reset"):
        env.step({"agent_0": 1, "agent_1": 1})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no action for agent_1"):
        env.step({"agent_0": 1})
    with pytest.raises(ValueError, match="out of range"):
        env.step({"agent_0": 1, "agent_1": env.get_total_actions()})
    with pytest.raises(TypeError):
        env.step({"agent_0": 1.0, "agent_1": 1})
    with pytest.raises(TypeError, match="dict"):
        env.step([1, 1])
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=2**64)
    env.step({"agent_0": np.int32(1), "agent_1": np.uint8(1)})
    while env.agents:
        env.step(dict.fromkeys(env.agents, 1))
    with pytest.raises(ValueError, match="ended"):
        env.step({"agent_0": 1, "agent_1": 1})
    assert env.episode_metrics is not None and 0 < env.episode_metrics["length"] <= env.episode_limit
