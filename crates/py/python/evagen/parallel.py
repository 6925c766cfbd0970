"""`ParallelEnv`: one evagen environment as a PettingZoo ParallelEnv, with SMAC's methods."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pettingzoo

from . import _native
from ._common import check_seed, options_json


class ParallelEnv(pettingzoo.ParallelEnv):
    """Environment ``name`` as a ``pettingzoo.ParallelEnv``.

    Agents are ``agent_0 … agent_{N-1}``; every agent gets the team reward; ``agents`` stays
    full for the whole episode (a dead combat unit acts with its mask's no-op) and empties when
    the episode ends: there is no auto-reset. Observations and states are ``float32`` ``Box``
    spaces without bounds (the suites declare none), actions ``Discrete(n_actions)``.

    ``infos[agent]`` is ``{"action_mask": int8 [n_actions]}`` at reset and at every step; the
    metrics of an ended episode (success, return, length and the suite's own) are in
    ``episode_metrics`` (``None`` while an episode runs).

    ``reset(seed=s)`` plays the Rust episode of seed ``s`` (``MultiAgentEnv::reset(s)``, the
    ``seed`` an ended ``VecEnv`` episode reports); ``reset()`` without a seed plays the next
    episode of the stream derived from the last seed given (seed 0 if none was). ``reset``'s
    ``options`` are accepted and ignored: env options are fixed at construction.

    An action an agent's mask forbids is replaced by its lowest-numbered legal action (the
    suites' own fallback: stop, or no-op for a dead unit, in combat; hover in UAV-MEC), counted
    by ``illegal_actions``; an action outside ``0..n_actions`` is a ``ValueError``.

    ``render()`` with ``render_mode="rgb_array"`` returns the suite's frame, ``uint8 [H, W, 3]``.
    The env pickles (SuperSuit and vector wrappers copy envs with cloudpickle): mid-episode it
    comes back at the same step by replaying the episode's actions.

    SMAC's methods, for EPyMARL: ``get_obs()``, ``get_obs_agent(i)``, ``get_state()``,
    ``get_avail_actions()``, ``get_avail_agent_actions(i)``, ``get_obs_size()``,
    ``get_state_size()``, ``get_total_actions()``, ``get_env_info()``, ``get_stats()``.
    """

    metadata = {"name": "evagen", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, name: str, render_mode: str | None = None, options: dict[str, Any] | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._name = name
        self._options = None if options is None else dict(options)
        self._native = _native.Env(name, options_json(options))
        spec = self._native.spec()
        self.render_mode = render_mode
        self.n_agents: int = spec["n_agents"]
        self.episode_limit: int = spec["episode_limit"]
        self.metric_names: list[str] = list(spec["metrics"])
        self._obs_dim, self._state_dim, self._n_actions = spec["obs_dim"], spec["state_dim"], spec["n_actions"]
        self.possible_agents = [f"agent_{i}" for i in range(self.n_agents)]
        self.agents: list[str] = []
        box = lambda dim: gymnasium.spaces.Box(-np.inf, np.inf, (dim,), np.float32)  # noqa: E731
        self.observation_spaces = {a: box(self._obs_dim) for a in self.possible_agents}
        self.action_spaces = {a: gymnasium.spaces.Discrete(self._n_actions) for a in self.possible_agents}
        self.state_space = box(self._state_dim)
        self.episode_seed: int | None = None
        self.episode_metrics: dict[str, float] | None = None

    @property
    def name(self) -> str:
        """The registry name."""
        return self._name

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self.action_spaces[agent]

    def _dicts(self, obs: np.ndarray, mask: np.ndarray) -> tuple[dict, dict]:
        agents = self.possible_agents
        return (
            {a: obs[i] for i, a in enumerate(agents)},
            {a: {"action_mask": mask[i]} for i, a in enumerate(agents)},
        )

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs, mask, self.episode_seed = self._native.reset(check_seed(seed))
        self.agents = list(self.possible_agents)
        self.episode_metrics = None
        return self._dicts(obs, mask)

    def step(self, actions: dict[str, int]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise ValueError("the episode has ended (or the env was never reset): call reset()")
        try:
            chosen = [actions[a] for a in self.possible_agents]
        except KeyError as e:
            raise ValueError(f"no action for {e.args[0]}: every agent acts at every step") from None
        except TypeError:
            raise TypeError(f"actions must be a dict of agent → action, got {type(actions).__name__}") from None
        obs, mask, reward, terminated, truncated, metrics = self._native.step(chosen)
        agents = self.possible_agents
        observations, infos = self._dicts(obs, mask)
        rewards = dict.fromkeys(agents, reward)
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self.agents = []
            self.episode_metrics = metrics
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        return self._native.state()

    def sample_actions(self) -> dict[str, int]:
        """Uniformly random legal actions for the current masks, drawn in Rust from stream 1 of
        the episode seed: after ``reset(seed=s)`` they play the random-policy episode of seed
        ``s`` of ``evagen baseline`` (an unpickled env restarts this stream)."""
        return dict(zip(self.possible_agents, self._native.sample_actions()))

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: construct the env with render_mode='rgb_array'")
            return None
        return self._native.render()

    def close(self) -> None:
        """Nothing to release."""

    @property
    def illegal_actions(self) -> int:
        """How many illegal actions were replaced so far."""
        return self._native.illegal_actions

    # Pickling: the Rust env is rebuilt from its name and options and replayed to where it was.
    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k != "_native"}
        state["_snapshot"] = self._native.snapshot()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        snapshot = state.pop("_snapshot")
        self.__dict__.update(state)
        self._native = _native.Env(self._name, options_json(self._options))
        self._native.restore(snapshot)

    # SMAC's interface (EPyMARL's MultiAgentEnv), on the running episode.
    def get_obs_size(self) -> int:
        return self._obs_dim

    def get_state_size(self) -> int:
        return self._state_dim

    def get_total_actions(self) -> int:
        return self._n_actions

    def get_obs(self) -> list[np.ndarray]:
        """Every agent's observation, ``float32 [obs_dim]`` each."""
        return list(self._native.observe()[0])

    def get_avail_actions(self) -> list[np.ndarray]:
        """Every agent's mask, ``int8 [n_actions]`` each."""
        return list(self._native.observe()[1])

    def get_obs_agent(self, agent_id: int) -> np.ndarray:
        return self.get_obs()[agent_id]

    def get_avail_agent_actions(self, agent_id: int) -> np.ndarray:
        return self.get_avail_actions()[agent_id]

    def get_state(self) -> np.ndarray:
        return self.state()

    def get_env_info(self) -> dict[str, int]:
        return {
            "state_shape": self._state_dim,
            "obs_shape": self._obs_dim,
            "n_actions": self._n_actions,
            "n_agents": self.n_agents,
            "episode_limit": self.episode_limit,
        }

    def get_stats(self) -> dict:
        return {}

    def __repr__(self) -> str:
        return f"ParallelEnv({self._name!r})"
