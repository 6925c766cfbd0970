"""What the Python classes share: env options and seeds as the native module takes them."""

from __future__ import annotations

import json
from typing import Any


def options_json(options: dict[str, Any] | None) -> str | None:
    """Env options as the native module takes them: a JSON object of the CLI's option keys
    (``{"combat.collisions": "push"}``) or the same as nested tables
    (``{"combat": {"collisions": "push"}}``); Rust checks them."""
    if options is None:
        return None
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict of env options, got {type(options).__name__}")
    try:
        return json.dumps(options)
    except (TypeError, ValueError) as e:
        raise TypeError(f"options must hold only strings, numbers, booleans and dicts: {e}") from None


def check_seed(seed: int | None) -> int | None:
    """``seed`` if it is None or an integer in [0, 2**64), else a ``ValueError``/``TypeError``."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not hasattr(seed, "__index__"):
        raise TypeError(f"a seed must be an integer, got {type(seed).__name__}")
    seed = seed.__index__()
    if not 0 <= seed < 2**64:
        raise ValueError(f"a seed must be in [0, 2**64), got {seed}")
    return seed
