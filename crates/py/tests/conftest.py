"""Shared by the Python tests: the presets they cover, bit-exact comparison and the CLI binary."""

from __future__ import annotations

import os
import pathlib
import shutil

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]

#: At least one preset of every suite and every stressor kind: GridWorld's held and latched
#: doors, drift, dummy triggers and coins, MACE's own layout; combat's occlusion, noise and decoys,
#: the dense reward and all three maps; UAV-MEC's base, bursty-arrival and extreme presets.
PRESETS = [
    "pass/TCB",
    "multiroom/CAT",
    "secretroom/mace",
    "3m/FULL",
    "8m/DEC-L",
    "2m_vs_1z/CBC",
    "3m/dense",
    "urban/base",
    "emergency/burst",
    "dense/extreme",
]


def same_bits(a, b) -> bool:
    """Whether two arrays hold the same values bit for bit (shape, dtype and every byte)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.fixture(scope="session")
def evagen_cli() -> str:
    """The `evagen` binary: $EVAGEN_BIN, else the workspace's target/release/evagen."""
    path = os.environ.get("EVAGEN_BIN") or str(REPO / "target" / "release" / "evagen")
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        found = shutil.which("evagen")
        if found is None:
            pytest.fail(f"no evagen binary at {path}: run `cargo build --release -p evagen-cli` or set EVAGEN_BIN")
        path = found
    return path
