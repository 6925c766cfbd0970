"""The README's EPyMARL snippet registers an env that plays an episode through SMAC's interface."""

from __future__ import annotations

import re

import numpy as np
from conftest import REPO


def test_epymarl_snippet_plays_an_episode():
    readme = (REPO / "README.md").read_text()
    (block,) = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "REGISTRY" in b]
    scope = {"REGISTRY": {}}
    exec(block, scope)  # noqa: S102 - the README's own code
    env = scope["REGISTRY"]["evagen"](key="3m/FULL", seed=5, common_reward=True, reward_scalarisation="sum")
    info = env.get_env_info()
    assert (info["n_agents"], info["n_actions"], info["episode_limit"]) == (3, 19, 60)
    obs, _ = env.reset()
    assert len(obs) == 3 and obs[0].shape == (info["obs_shape"],) and env.get_state().shape == (info["state_shape"],)
    rng = np.random.default_rng(0)
    for t in range(info["episode_limit"]):
        avail = np.stack(env.get_avail_actions())
        actions = [rng.choice(np.flatnonzero(row)) for row in avail]
        obs, reward, terminated, truncated, stats = env.step(actions)
        if terminated or truncated:
            break
    assert t + 1 == stats["length"] and {"success", "allies_alive"} <= set(stats)
    assert env.illegal_actions == 0
