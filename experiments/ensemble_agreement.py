"""Do the members of a snapshot ensemble agree, and does one of them dominate its mean?

    .venv/bin/python experiments/ensemble_agreement.py \
        --net ../shared/scenarios/ingolstadt7/ingolstadt7.sumocfg \
        --snapshots results/ens/ingolstadt7/models/s0/model.pt --preset resco_city_release --seed 200000

Runs one model greedily (``--drive``; default the training's selected model next to
``--snapshots``) for one episode on seed ``--seed`` and records every decision's observations
and action masks, every agent's. On those observations it scores each member: a training's
snapshots (``--snapshots``: the ``snapshots`` of a checkpoint written with ``[train] ensemble``)
or any checkpoints of one training (``--checkpoints``). It prints, per member, the mean of its
Q-values over the valid actions (the level: the value of the states), the mean spread between
its best and worst valid action and between its two best (the scale that decides how much its
vote weighs in the mean), and how often its greedy action is the ensemble's; then how often
two members agree, how often the ensemble takes an action no member would, and how often
an ensemble of the members' Q-values centred per decision and divided by each member's own
spread acts as the plain mean does. A member whose spread is several times the others' would
dominate the mean; equal spreads and agreement near 1 say the mean is a vote among members that
mostly agree.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from marl_tsc.dqn import q_rows
from marl_tsc.evaluation import evaluation_run
from marl_tsc.learner import ensemble_state, load_checkpoint, model_state, model_to_use, q_network
from marl_tsc.presets import load_preset
from marl_tsc.tables import markdown_table


def members_of(args: argparse.Namespace) -> tuple[list[str], list[dict]]:
    """The members' names and model states: the snapshots of one checkpoint, or checkpoints."""
    if args.snapshots:
        state = load_checkpoint(args.snapshots)
        if not state.get("snapshots"):
            raise SystemExit(f"--snapshots {args.snapshots}: the checkpoint holds no snapshots")
        if len(state["snapshots"]) < 2:
            raise SystemExit(f"--snapshots {args.snapshots}: an ensemble needs at least 2 members")
        return [f"episode {e}" for e, _ in state["snapshots"]], [
            model_state(state, q=weights) for _, weights in state["snapshots"]
        ]
    if len(args.checkpoints) < 2:
        raise SystemExit("--checkpoints: an ensemble needs at least 2 members")
    states = [load_checkpoint(path) for path in args.checkpoints]
    ensemble_state(states)  # the same check an ensemble's members pass: one training's models
    return [Path(p).name for p in args.checkpoints], states


def decisions(net: str, drive: Path, preset: str, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Observations (n, obs_dim) and action masks (n, n_actions) of every agent at every decision
    of one greedy episode of ``drive`` on ``seed``, and the episode's delay (s/veh)."""
    env, model = evaluation_run(net, "dqn", {"checkpoint": str(drive)}, load_preset(preset).env, seed)
    observations, infos = env.reset(seed=seed)
    model.reset(env, seed)
    obs, masks = [], []
    try:
        while env.agents:
            obs += [observations[a] for a in env.agents]
            masks += [infos[a]["action_mask"] for a in env.agents]
            observations, _, _, _, infos = env.step(model.act(observations, infos))
    finally:
        env.close()
    delay = next(iter(infos.values()))["metrics"]["delay"]
    return np.stack(obs).astype(np.float32) * model.obs_scale, np.stack(masks).astype(bool), delay


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True)
    members = parser.add_mutually_exclusive_group(required=True)
    members.add_argument("--snapshots", type=Path, help="a checkpoint whose snapshots are the members")
    members.add_argument(
        "--checkpoints", type=Path, nargs="+", help="the members: checkpoints of one training"
    )
    parser.add_argument("--drive", type=Path, help="the model that drives the episode (default: selected)")
    parser.add_argument("--preset", required=True)
    parser.add_argument("--seed", type=int, default=200000, help="SUMO seed (default: validation 200000)")
    args = parser.parse_args(argv)
    names, states = members_of(args)
    drive = args.drive or model_to_use(args.snapshots or args.checkpoints[-1])
    obs, mask, delay = decisions(args.net, drive, args.preset, args.seed)
    with torch.no_grad():
        q = np.stack([q_rows(q_network(s), torch.from_numpy(obs)).numpy() for s in states])  # (m, n, a)
    valid = np.where(mask, q, np.nan)
    greedy = np.where(mask, q, -np.inf).argmax(2)  # (m, n)
    ensemble = np.where(mask, q.mean(0), -np.inf).argmax(1)
    top2 = -np.sort(-np.where(mask, q, -np.inf), axis=2)[:, :, :2]
    two = mask.sum(1) > 1  # decisions with a choice
    spread = np.nanmax(valid, 2) - np.nanmin(valid, 2)  # (m, n)
    header = ("member", "Q level", "best - worst", "best - second", "acts as the ensemble")
    rows = [
        (
            name,
            f"{np.nanmean(valid[i]):.2f}",
            f"{spread[i][two].mean():.3f}",
            f"{(top2[i, two, 0] - top2[i, two, 1]).mean():.3f}",
            f"{(greedy[i] == ensemble).mean():.2f}",
        )
        for i, name in enumerate(names)
    ]
    pairs = [(greedy[i] == greedy[j]).mean() for i in range(len(names)) for j in range(i + 1, len(names))]
    alone = np.mean([ensemble[k] not in greedy[:, k] for k in range(len(ensemble))])
    centred = q - np.nanmean(valid, 2, keepdims=True)
    scaled = centred / np.nanmean(spread[:, two], 1)[:, None, None]
    normalised = np.where(mask, scaled.mean(0), -np.inf).argmax(1)
    print(
        f"{len(obs)} decisions ({two.sum()} with a choice) of {drive}, seed {args.seed}: {delay:.1f} s/veh\n"
    )
    print(markdown_table(header, rows))
    print(
        f"\ntwo members take the same action in {np.mean(pairs):.2f} of the decisions (the least"
        f" alike pair {min(pairs):.2f}); the ensemble takes an action no member would in {alone:.3f};"
        " an ensemble of Q-values centred and divided by each member's spread acts as the mean in"
        f" {(normalised == ensemble).mean():.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
