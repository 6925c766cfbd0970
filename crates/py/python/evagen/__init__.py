"""evagen from Python: every evagen environment as a zero-copy batched :class:`VecEnv` and as a
PettingZoo :class:`ParallelEnv`, and trained runs acting through :class:`Policy`.

The environments are evagen's Rust suites (MACE's GridWorld, SMAC-style combat, UAV-MEC with the
paper's stressors); ``names()`` lists them and ``spec(name)`` gives their sizes.
"""

from . import _native
from ._common import options_json
from .parallel import ParallelEnv
from .policy import Policy
from .vec_env import VecEnv

__all__ = ["ParallelEnv", "Policy", "VecEnv", "names", "spec"]


def names() -> list[str]:
    """Every registered environment name (``<task>/<preset>``), suite by suite."""
    return _native.names()


def spec(name: str, options: dict | None = None) -> dict:
    """The sizes of environment ``name``: n_agents, obs_dim, state_dim, n_actions,
    episode_limit, and the names of its suite's episode metrics.

    ``options`` are env options, as for :class:`VecEnv`. An unknown name is a ``ValueError``
    that suggests the nearest one.
    """
    return _native.spec(name, options_json(options))
