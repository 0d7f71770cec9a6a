"""Fingerprints of training and evaluation, to show that a refactor changed no number.

    .venv/bin/python -m experiments.fingerprint            # prints one line per fingerprint

Trains 2 short episodes with presets ``paper``, ``robust`` and ``city`` (``single``/P1, 300 s;
``grid2x2``/P1, 300 s) and prints a SHA-256 of the learned weights and of the training log, then
evaluates max-pressure and fixed-time for 2 runs and prints a hash of their metrics. Run it before
and after a change: identical lines mean identical behaviour (same seeds, same SUMO, same torch).
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path


def _digest(data: object) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def weights_digest(state_dict: dict) -> str:
    """SHA-256 (16 hex digits) of a torch state dict's tensors, in key order."""
    hasher = hashlib.sha256()
    for key in sorted(state_dict):
        hasher.update(key.encode())
        hasher.update(state_dict[key].detach().cpu().numpy().tobytes())
    return hasher.hexdigest()[:16]


def main() -> int:
    from marl_tsc.evaluation import evaluate, validate
    from marl_tsc.metrics import without_profile
    from marl_tsc.presets import load_preset
    from marl_tsc.training import TrainConfig, train

    with tempfile.TemporaryDirectory() as tmp:
        for preset in ("paper", "robust", "city"):
            for net in ("single", "grid2x2"):
                spec = load_preset(preset)
                config = TrainConfig(
                    net=net,
                    demand="P1",
                    episodes=2,
                    seed=3,
                    env_options={**spec.env, "horizon": 300},
                    dqn=spec.dqn.__class__(**{**spec.dqn.__dict__, "batch_size": 16}),
                    checkpoint=Path(tmp) / f"{preset}_{net}.pt",
                    validate_every=1 if preset == "robust" else 0,
                    validation_runs=1,
                )
                learner = train(config, validate if config.validate_every else None)
                log = [without_profile(row) for row in learner.log]
                weights = weights_digest(learner.q.state_dict())
                print(f"train {preset} {net}: weights {weights} log {_digest(log)}")
        result = evaluate(
            "single",
            ["P1", "P4"],
            ["max_pressure", "fixed", "actuated"],
            2,
            Path(tmp) / "eval",
            workers=1,
            env_options={"horizon": 300},
            progress=False,
        )
        for controller in ("max_pressure", "fixed", "actuated"):
            rows = [
                {k: v for k, v in without_profile(r).items() if k != "model"}
                for r in result.rows
                if r["controller"] == controller
            ]
            rows.sort(key=lambda r: (r["demand"], r["run"]))
            print(f"evaluate single P1 P4 {controller}: rows {_digest(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
