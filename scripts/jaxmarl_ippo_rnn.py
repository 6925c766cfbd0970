#!/usr/bin/env python3
"""Times JaxMARL's own IPPO-RNN baseline on SMAX 3m (the other side of scripts/jaxmarl_side_by_side.sh).

JaxMARL's baselines are not in its pip package: pass the `baselines/IPPO` directory of a
FLAIROx/JaxMARL checkout. Its `ippo_rnn_smax.py` is imported unmodified and run at its own
config (`config/ippo_rnn_smax.yaml`: 128 envs x 128 steps, GRU 128, 4 epochs x 4 minibatches)
on map 3m for UPDATES updates. The whole training program is compiled once ahead of time
(reported apart), then timed to completion. Prints one JSON object.

    python scripts/jaxmarl_ippo_rnn.py JAXMARL/baselines/IPPO [--updates 8]
"""

import argparse
import json
import os
import sys
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baselines", help="the baselines/IPPO directory of a JaxMARL checkout")
    parser.add_argument("--updates", type=int, default=8)
    parser.add_argument("--map", default="3m")
    args = parser.parse_args()
    sys.path.insert(0, os.path.abspath(args.baselines))
    import jax
    import wandb
    from omegaconf import OmegaConf

    import ippo_rnn_smax as baseline

    config = OmegaConf.to_container(OmegaConf.load(os.path.join(args.baselines, "config", "ippo_rnn_smax.yaml")))
    config["MAP_NAME"] = args.map
    config["TOTAL_TIMESTEPS"] = config["NUM_ENVS"] * config["NUM_STEPS"] * args.updates
    # The baseline logs every update through wandb.log.
    wandb.init(mode="disabled")
    train = baseline.make_train(config)
    rng = jax.random.PRNGKey(config["SEED"])
    t0 = time.perf_counter()
    compiled = jax.jit(train).lower(rng).compile()
    t1 = time.perf_counter()
    jax.block_until_ready(compiled(rng))
    t2 = time.perf_counter()
    env_steps = config["NUM_ENVS"] * config["NUM_STEPS"] * config["NUM_UPDATES"]
    report = {
        "jax": jax.__version__,
        "cpus": len(os.sched_getaffinity(0)),
        "map": args.map,
        "updates": config["NUM_UPDATES"],
        "env_steps": env_steps,
        "compile_s": round(t1 - t0, 2),
        "seconds": round(t2 - t1, 3),
        "env_steps_per_s": round(env_steps / (t2 - t1), 1),
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
