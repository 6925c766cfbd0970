"""`Policy`: a trained evagen run acting on observations from Python."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from . import _native

#: How to get a build with `Policy` (it needs the learner, burn, so it is a cargo feature).
INSTALL_HINT = 'pip install ./crates/py -C maturin.build-args="--features policy"'


class Policy:
    """The actor of a trained run, acting as ``evagen eval`` does (the same Rust code).

    ``act(obs, action_mask)`` chooses actions for a batch ``[E, N, …]`` of observations: the
    most probable legal one with ``deterministic=True`` (``evagen eval``'s greedy policy), else
    a draw from the evaluation's action stream (``evagen eval --sample``). The policy carries
    its own acting state: GRU states, and the random streams of EVA-Gen's messages and beliefs
    and CMiMC's messages. ``episode_start`` (``bool [E]``) marks the envs whose observation
    begins an episode; their recurrent state is zeroed first. E is fixed by the first ``act``
    after loading or ``reset()``; ``reset()`` starts over as ``evagen eval`` does, so acting on
    the episodes of ``VecEnv(policy.env, E, seed=policy.eval_seed)`` reproduces ``evagen eval
    --episodes E`` exactly.

    Acting is decentralised: each agent sees only its observation (and messages), never the
    global state.
    """

    def __init__(self, native: Any):
        self._native = native
        about = native.about()
        self.env: str = about["env"]
        self.env_options: dict[str, Any] = json.loads(about["env_options"])
        self.algo: str = about["algo"]
        self.seed: int = about["seed"]
        self.env_steps: int = about["env_steps"]
        self.eval_seed: int = about["eval_seed"]
        self.spec: dict[str, Any] = about["spec"]

    @classmethod
    def load(cls, run_dir: str | os.PathLike, checkpoint: int | None = None) -> Policy:
        """The run in ``run_dir`` at its checkpoint of ``checkpoint`` env steps (default: the
        newest), as ``evagen eval --run DIR [--checkpoint STEP]`` loads it. A missing run is a
        ``FileNotFoundError``, a corrupt or mismatched checkpoint a ``ValueError``."""
        if not hasattr(_native, "Policy"):
            raise ImportError(f"this evagen was built without Policy; reinstall it with: {INSTALL_HINT}")
        return cls(_native.Policy(os.fspath(run_dir), checkpoint))

    def act(self, obs, action_mask, deterministic: bool = True, episode_start=None) -> np.ndarray:
        """Actions ``int64 [E, N]`` for ``obs`` ``[E, N, obs_dim]`` under ``action_mask``
        ``[E, N, n_actions]`` (bool or 0/1 integers)."""
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        mask = np.asarray(action_mask)
        if mask.dtype != np.bool_:
            if mask.dtype.kind not in "iu":
                raise TypeError(f"action_mask must be bool or 0/1 integers, got dtype {mask.dtype}")
            mask = mask != 0
        if obs.ndim != 3 or mask.ndim != 3:
            raise ValueError(
                f"obs and action_mask must be [E, N, …] batches, got shapes {obs.shape} and {mask.shape}"
            )
        starts = None if episode_start is None else np.ascontiguousarray(episode_start, dtype=np.bool_)
        return self._native.act(obs, np.ascontiguousarray(mask), bool(deterministic), starts)

    def reset(self) -> None:
        """Forgets the acting state: the next ``act`` starts as ``evagen eval`` does."""
        self._native.reset()

    def __repr__(self) -> str:
        return f"Policy({self.algo} on {self.env}, seed {self.seed}, {self.env_steps} env steps)"
