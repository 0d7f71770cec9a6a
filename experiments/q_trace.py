"""What a trained model's Q-values say at one light through one evaluation run.

    .venv/bin/python experiments/q_trace.py --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --checkpoint results/resco_fresh/cologne3/models/s0/model.best.pt \
        --preset experiments/presets/resco_unblock.toml --seed 100015 --light 360086 --every 100

Runs the model greedily on evaluation seed ``--seed`` with the env options evaluation gives it
(the preset's, then the model's own), and every ``--every`` simulated seconds prints, for light
``--light``: the largest and summed vehicle counts of its observation (halting and moving per
lane), its minutes in the current green, its Q-values, and the Q-values again with the minutes
capped at 1 and with every count capped at 10: whether a ranking rests on values training
rarely saw. Delay of the run at the end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from marl_tsc.evaluation import evaluation_run
from marl_tsc.presets import load_preset


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--preset", required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--light", required=True, help="the agent (traffic light id) to trace")
    parser.add_argument("--every", type=int, default=100, help="seconds between rows")
    args = parser.parse_args(argv)
    preset_env = load_preset(args.preset).env
    env, model = evaluation_run(args.net, "dqn", {"checkpoint": args.checkpoint}, preset_env, args.seed)
    # the per-lane counts come first, then the phase, the minutes in green, and with option
    # junction_id the agent's one-hot last
    one_hot = len(env.possible_agents) if env.options.junction_id else 0
    minutes = model.obs_dim - one_hot - 1
    width = minutes - model.n_actions

    print("| time s | max count | summed counts | minutes in green | Q | Q, minutes <= 1 | Q, counts <= 10 |")
    print("|---|---|---|---|---|---|---|")
    observations, infos = env.reset(seed=args.seed)
    model.reset(env, args.seed)
    next_row = env.simulation.time()
    while env.agents:
        now = env.simulation.time()
        if now >= next_row and args.light in observations:
            obs = observations[args.light]
            short, capped = obs.copy(), obs.copy()
            short[minutes] = min(short[minutes], 1.0)
            capped[:width] = np.minimum(capped[:width], 10)
            cells = [" ".join(f"{v:.1f}" for v in model.q_values(o[None])[0]) for o in (obs, short, capped)]
            print(f"| {now:.0f} | {obs[:width].max():g} | {obs[:width].sum():g} | {obs[minutes]:.2f} | "
                  + " | ".join(cells) + " |")  # fmt: skip
            next_row += args.every
        observations, _, _, _, infos = env.step(model.act(observations, infos))
    print(f"delay of the run: {next(iter(infos.values()))['metrics']['delay']:.1f} s/veh")
    return 0


if __name__ == "__main__":
    sys.exit(main())
