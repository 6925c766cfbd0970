"""`VecEnv`: E evagen environments stepped in lockstep in Rust, read through numpy views."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _native
from ._common import check_seed, options_json


def _view(key: str, doc: str) -> property:
    """A property returning the buffer ``key`` (a view, or a copy with ``copy=True``)."""
    return property(lambda self: self._out(self._views[key]), doc=doc)


class VecEnv:
    """``num_envs`` environments ``name`` stepped together in Rust with the GIL released.

    Env ``k`` of a ``VecEnv`` of seed ``s`` plays the episodes of env ``k`` of Rust's
    ``evagen_envs::VecEnv`` (and of a CLI run's envs) of seed ``s``: it draws its episode seeds
    from the stream ``(s, k)``.

    Arrays: ``obs`` ``float32 [E, N, obs_dim]``, ``reward`` ``float32 [E]`` (the team reward),
    ``terminated``/``truncated`` ``bool [E]``, ``state`` ``float32 [E, state_dim]``,
    ``action_mask`` ``bool [E, N, n_actions]`` and ``episode_seeds`` ``uint64 [E]`` (the seeds
    of the running episodes).

    Auto-reset happens in the same step, as in Rust: when env ``k``'s episode ends, ``obs[k]`` is
    already the first observation of its next episode, and ``infos`` holds ``final_obs`` and
    ``final_state`` (the last observation and state of the ended episode, valid where
    ``infos["_final"]``), and ``episode``: per env the ended episode's ``success``,
    ``return``, ``length``, ``seed`` (``reset(seed)`` of a ``ParallelEnv`` replays it) and every
    metric of the suite (``spec(name)["metrics"]``), valid where ``infos["_episode"]`` (the same
    mask as ``_final``) and zero elsewhere.

    With ``copy=False`` (the default) every array returned is a read-only view of the Rust
    buffers, which the next ``step`` or ``reset`` overwrites: copy what you keep. With
    ``copy=True`` they are fresh arrays. Don't read the views from another thread while a
    ``step`` runs.

    ``options`` are env options with the CLI's keys, e.g. ``{"combat.collisions": "push"}``;
    ``threads > 1`` steps the envs on that many threads.

    An action an agent's mask forbids is replaced by its lowest-numbered legal action (the
    suites' own fallback: stop, or no-op for a dead unit, in combat; hover in UAV-MEC), counted
    by ``illegal_actions``; an action outside ``0..n_actions`` is a ``ValueError``.
    """

    def __init__(
        self,
        name: str,
        num_envs: int,
        seed: int = 0,
        threads: int = 1,
        options: dict[str, Any] | None = None,
        copy: bool = False,
    ):
        seed = check_seed(seed)
        if seed is None:
            raise TypeError("seed must be an integer")
        self._native = _native.VecEnv(name, num_envs, seed, threads, options_json(options))
        spec = self._native.spec()
        self.name: str = spec["name"]
        self.num_envs: int = num_envs
        self.n_agents: int = spec["n_agents"]
        self.obs_dim: int = spec["obs_dim"]
        self.state_dim: int = spec["state_dim"]
        self.n_actions: int = spec["n_actions"]
        self.episode_limit: int = spec["episode_limit"]
        self.metric_names: list[str] = list(spec["metrics"])
        self.copy = copy
        views = self._native.buffers()
        for view in views.values():
            view.flags.writeable = False
        self._views = views
        metrics = views["metrics"]
        self._episode = {key: views[key] for key in ("success", "return", "length", "seed")}
        self._episode.update({m: metrics[:, j] for j, m in enumerate(self.metric_names)})

    def _out(self, array: np.ndarray) -> np.ndarray:
        return array.copy() if self.copy else array

    def _infos(self) -> dict[str, Any]:
        v, out = self._views, self._out
        episode = {key: out(array) for key, array in self._episode.items()}
        final = out(v["final"])
        return {
            "final_obs": out(v["final_obs"]),
            "final_state": out(v["final_state"]),
            "_final": final,
            "episode": episode,
            "_episode": final,
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Starts new episodes in every env and returns ``(obs, infos)``.

        With ``seed`` they are the episodes of a fresh ``VecEnv`` of that seed; without, each
        env's next episode (except on the first call after construction, which returns the
        episodes construction started). ``options`` must be None: env options are fixed at
        construction.
        """
        if options is not None:
            raise ValueError("env options are fixed at construction: pass them to VecEnv(...)")
        self._native.reset(check_seed(seed))
        return self._out(self._views["obs"]), {}

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Steps every env with ``actions`` (integers ``[E, N]``, any integer dtype) and returns
        ``(obs, reward, terminated, truncated, infos)``; ended episodes restart at once."""
        actions = np.asarray(actions)
        if actions.dtype.kind not in "iu":
            raise TypeError(f"actions must be integers, got dtype {actions.dtype}")
        if actions.dtype != np.int64 or not actions.flags.c_contiguous:
            actions = np.ascontiguousarray(actions, dtype=np.int64)
        self._native.step(actions)
        v, out = self._views, self._out
        return out(v["obs"]), out(v["reward"]), out(v["terminated"]), out(v["truncated"]), self._infos()

    def sample_actions(self) -> np.ndarray:
        """Uniformly random legal actions for the current masks, ``int64 [E, N]``, drawn in Rust
        (the sampler of ``evagen bench env``, from a stream of the seed)."""
        return self._native.sample_actions()

    obs = _view("obs", "Observations to act on, ``float32 [E, N, obs_dim]``.")
    state = _view("state", "Global states, ``float32 [E, state_dim]``.")
    action_mask = _view("action_mask", "Legal actions, ``bool [E, N, n_actions]``.")
    episode_seeds = _view("episode_seeds", "Seeds of the running episodes, ``uint64 [E]``.")

    @property
    def illegal_actions(self) -> int:
        """How many illegal actions were replaced so far."""
        return self._native.illegal_actions

    def close(self) -> None:
        """Nothing to release (the Rust envs go with the object)."""

    def __len__(self) -> int:
        return self.num_envs

    def __repr__(self) -> str:
        return f"VecEnv({self.name!r}, num_envs={self.num_envs})"
