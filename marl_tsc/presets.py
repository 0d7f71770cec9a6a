"""Presets: TOML files naming the env options, the learner's hyper-parameters and the training
budget. Shipped presets live in ``experiments/presets/`` (in an installed wheel:
``marl_tsc/data/presets/``) (``paper``: Table II exactly); any path
to a ``.toml`` file works too. Unknown sections or keys are errors, named."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

from marl_tsc.dqn import DQNConfig
from marl_tsc.env import OPTION_NAMES
from marl_tsc.files import package_data, read_toml
from marl_tsc.metrics import METRIC_NAMES

PRESETS_DIR = package_data("presets")


@dataclass(frozen=True)
class Preset:
    """A loaded preset: ``env`` options, ``dqn`` config, ``episodes`` of training, and model
    selection: validate every ``validate_every`` episodes on ``validation_runs`` validation
    seeds (0: use the last model), keeping the model of the lowest mean ``validation_metric``;
    ``keep_validated`` keeps every validated model too (:class:`marl_tsc.training.TrainConfig`)."""

    name: str
    path: Path
    env: dict
    dqn: DQNConfig
    episodes: int
    validate_every: int = 0
    validation_runs: int = 5
    validation_metric: str = "avg_queue"
    keep_validated: bool = False


def available() -> list[str]:
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def load_preset(name_or_path: str | Path) -> Preset:
    """Load a shipped preset by name, or a preset file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = PRESETS_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ValueError(
                f"unknown preset {str(name_or_path)!r}; expected one of {available()} or a .toml path"
            )
    data = read_toml(path)
    unknown = sorted(set(data) - {"env", "dqn", "train"})
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {unknown}; expected [env], [dqn], [train]")
    checks = {
        "env": set(OPTION_NAMES),
        "dqn": {f.name for f in fields(DQNConfig)},
        "train": {"episodes", "validate_every", "validation_runs", "validation_metric", "keep_validated"},
    }
    for section, allowed in checks.items():
        bad = sorted(set(data.get(section, {})) - allowed)
        if bad:
            raise ValueError(
                f"{path}: unknown key(s) {bad} in [{section}]; expected some of {sorted(allowed)}"
            )
    dqn = dict(data.get("dqn", {}))
    if "hidden" in dqn:
        dqn["hidden"] = tuple(dqn["hidden"])
    try:
        config = DQNConfig(**dqn)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: bad [dqn] value: {err}") from err
    train = data.get("train", {})
    counts = {"episodes": 200, "validate_every": 0, "validation_runs": 5}
    for key, default in counts.items():
        value = counts[key] = train.get(key, default)
        low = 0 if key == "validate_every" else 1
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ValueError(f"{path}: [train] {key} must be an int >= {low}, got {value!r}")
    metric = train.get("validation_metric", "avg_queue")
    if metric not in METRIC_NAMES:
        raise ValueError(
            f"{path}: [train] validation_metric {metric!r} is not a metric; "
            f"expected one of {list(METRIC_NAMES)}"
        )
    keep = train.get("keep_validated", False)
    if not isinstance(keep, bool):
        raise ValueError(f"{path}: [train] keep_validated must be true or false, got {keep!r}")
    env = dict(data.get("env", {}))
    return Preset(path.stem, path, env, config, **counts, validation_metric=metric, keep_validated=keep)
