"""Presets: TOML files naming the env options, the learner's hyper-parameters and the training
budget. Shipped presets live in ``experiments/presets/`` (``paper``: Table II exactly); any path
to a ``.toml`` file works too. Unknown sections or keys are errors, named."""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields
from pathlib import Path

from marl_tsc.dqn import DQNConfig
from marl_tsc.env import OPTION_NAMES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PRESETS_DIR = Path(__file__).resolve().parent.parent / "experiments" / "presets"


@dataclass(frozen=True)
class Preset:
    """A loaded preset: ``env`` options, ``dqn`` config, ``episodes`` of training."""

    name: str
    path: Path
    env: dict
    dqn: DQNConfig
    episodes: int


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
    if not path.is_file():
        raise FileNotFoundError(f"preset file not found: {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path} is not valid TOML: {err}") from err
    unknown = sorted(set(data) - {"env", "dqn", "train"})
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {unknown}; expected [env], [dqn], [train]")
    checks = {
        "env": set(OPTION_NAMES),
        "dqn": {f.name for f in fields(DQNConfig)},
        "train": {"episodes"},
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
    episodes = data.get("train", {}).get("episodes", 200)
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"{path}: [train] episodes must be an int >= 1, got {episodes!r}")
    return Preset(path.stem, path, dict(data.get("env", {})), config, episodes)
