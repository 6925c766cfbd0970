"""`evagen table --json` is marl-eval's raw-data format: marl-eval's own DiagnoseData accepts it
(the same methods on every task, the same number of runs per method, the same number of steps per
run, the same metrics on every step) for a sweep of two tasks, two methods and two seeds."""

from __future__ import annotations

import json
import subprocess

from marl_eval.utils.diagnose_data_errors import DiagnoseData

SWEEP = """
name = "marl_eval"
steps = 100
seeds = [0, 1]
envs = ["pass/CRB", "pass/PFS"]
out = "runs"
set = ["n_envs=2", "rollout_len=25", "eval_interval=50", "eval_episodes=3", "ppo.epochs=1"]
[[algos]]
algo = "mappo"
[[algos]]
algo = "ippo"
"""


def test_the_table_export_passes_marl_evals_diagnosis(tmp_path, evagen_cli):
    (tmp_path / "s.toml").write_text(SWEEP)
    subprocess.run([evagen_cli, "sweep", "run", "s.toml", "--workers", "2"], cwd=tmp_path, check=True)
    subprocess.run([evagen_cli, "table", "s.toml", "--json", "m.json"], cwd=tmp_path, check=True, capture_output=True)
    data = json.loads((tmp_path / "m.json").read_text())
    run = data["gridworld"]["pass/CRB"]["mappo"]["seed_0"]
    assert [run[f"step_{k}"]["step_count"] for k in range(3)] == [0, 50, 100]
    assert len(run["absolute_metrics"]["success_rate"]) == 3, "one value per evaluation episode"
    verdict = DiagnoseData(data).check_data()
    assert verdict == {
        "gridworld": {
            "valid_algorithms": True,
            "valid_algorithm_names": True,
            "valid_runs": True,
            "valid_steps": True,
            "valid_metrics": True,
        }
    }
