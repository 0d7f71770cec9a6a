"""Presets: TOML files naming the env options, the learner's hyper-parameters and the training
budget. ``python -m marl_tsc.presets`` lists the shipped presets, each with its purpose;
``python -m marl_tsc.presets NAME`` prints one resolved, every key with the file it comes from.
The four shipped presets live in ``experiments/presets/`` (in an installed wheel:
``marl_tsc/data/presets/``): ``paper`` (Table II exactly), ``robust`` (the paper intersection
and generated networks), ``resco`` (RESCO's own setup, for comparison) and ``city`` (real
cities; the benchmark's default). Any path to a ``.toml`` file works too (the ablations'
variants in ``experiments/ablation_cities/`` run so). Unknown sections or keys are errors, named.

A preset file may name its ``purpose = "..."`` in one line (not inherited).

A preset may start with ``extends = "NAME"`` (a shipped preset) or ``extends = "PATH.toml"``
(relative to the extending file): it then holds only what it changes. Its ``[env]``, ``[dqn]``
and ``[train]`` keys replace the base's one key at a time (a list replaces the whole list); keys
it does not name are the base's, which may extend another preset in turn."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from marl_tsc.dqn import DQNConfig
from marl_tsc.env import OPTION_DEFAULTS, OPTION_NAMES
from marl_tsc.files import package_data, read_toml
from marl_tsc.metrics import METRIC_NAMES

PRESETS_DIR = package_data("presets")


@dataclass(frozen=True)
class Preset:
    """A loaded preset: ``env`` options, ``dqn`` config, ``episodes`` of training, and model
    selection: validate every ``validate_every`` episodes on ``validation_runs`` validation
    seeds (0: use the last model), keeping the model of the lowest mean ``validation_metric``;
    ``keep_validated`` keeps every validated model too; ``ensemble`` K >= 2 also validates the
    snapshot ensemble of the last K validated models (:class:`marl_tsc.training.TrainConfig`)."""

    name: str
    path: Path
    env: dict
    dqn: DQNConfig
    episodes: int
    validate_every: int = 0
    validation_runs: int = 5
    validation_metric: str = "avg_queue"
    keep_validated: bool = False
    ensemble: int = 0
    bases: tuple[Path, ...] = ()
    """The files this preset ``extends``, nearest first (empty for a preset that stands alone)."""
    purpose: str = ""
    """The file's own one-line ``purpose`` (empty where it names none)."""


def available() -> list[str]:
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


SECTIONS = ("env", "dqn", "train")
TRAIN_KEYS = (
    "episodes",
    "validate_every",
    "validation_runs",
    "validation_metric",
    "keep_validated",
    "ensemble",
)


def _preset_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """The file of a shipped preset's name, or a ``.toml`` path (relative to ``relative_to``)."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        return relative_to / path if relative_to is not None and not path.is_absolute() else path
    path = PRESETS_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise ValueError(
            f"unknown preset {str(name_or_path)!r}; expected one of {available()} or a .toml path"
        )
    return path


def _check_keys(path: Path, data: dict) -> None:
    unknown = sorted(set(data) - {"extends", "purpose", *SECTIONS})
    if unknown:
        raise ValueError(
            f"{path}: unknown section(s) {unknown}; expected [env], [dqn], [train] "
            "(and extends = ..., purpose = ...)"
        )
    if not isinstance(data.get("purpose", ""), str):
        raise ValueError(f"{path}: purpose must be a one-line string, got {data['purpose']!r}")
    checks = {"env": set(OPTION_NAMES), "dqn": {f.name for f in fields(DQNConfig)}, "train": set(TRAIN_KEYS)}
    for section, allowed in checks.items():
        if not isinstance(data.get(section, {}), dict):
            raise ValueError(f"{path}: {section} must be a [{section}] table")
        bad = sorted(set(data.get(section, {})) - allowed)
        if bad:
            raise ValueError(
                f"{path}: unknown key(s) {bad} in [{section}]; expected some of {sorted(allowed)}"
            )


def _read_chain(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, tuple[Path, ...]]:
    """``path``'s sections with every ``extends`` resolved, and the files it extends (nearest
    first). Keys are checked per file, so an error names the file that holds the key."""
    data = read_toml(path)
    _check_keys(path, data)
    if "extends" not in data:
        return {section: dict(data.get(section, {})) for section in SECTIONS}, ()
    base_name = data["extends"]
    if not isinstance(base_name, str) or not base_name:
        raise ValueError(f"{path}: extends must be a preset name or a .toml path, got {base_name!r}")
    try:
        base_path = _preset_path(base_name, relative_to=path.parent)
    except ValueError as err:
        raise ValueError(f"{path}: extends {base_name!r}: {err}") from err
    if not base_path.is_file():
        raise ValueError(f"{path}: extends {base_name!r}, but {base_path} is not a file")
    seen = (*chain, path.resolve())
    if base_path.resolve() in seen:
        loop = " -> ".join(str(p) for p in (*seen, base_path.resolve()))
        raise ValueError(f"{path}: extends {base_name!r}, which extends back to it: {loop}")
    merged, bases = _read_chain(base_path, seen)
    for section in SECTIONS:
        merged[section].update(data.get(section, {}))
    return merged, (base_path, *bases)


def load_preset(name_or_path: str | Path) -> Preset:
    """Load a shipped preset by name, or a preset file by path, with what it ``extends``."""
    path = _preset_path(name_or_path)
    data, bases = _read_chain(path)
    dqn = data["dqn"]  # _read_chain gives every section, as fresh dicts
    if "hidden" in dqn:
        dqn["hidden"] = tuple(dqn["hidden"])
    try:
        config = DQNConfig(**dqn)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: bad [dqn] value: {err}") from err
    train = data["train"]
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
    ensemble = train.get("ensemble", 0)
    if not isinstance(ensemble, int) or isinstance(ensemble, bool) or ensemble == 1 or ensemble < 0:
        raise ValueError(
            f"{path}: [train] ensemble must be 0 (no ensemble) or an int >= 2 (validated models "
            f"in the ensemble), got {ensemble!r}"
        )
    if ensemble and not counts["validate_every"]:
        raise ValueError(
            f"{path}: [train] ensemble = {ensemble} needs validate_every > 0 "
            "(its members are validated models)"
        )
    env = data["env"]
    purpose = read_toml(path).get("purpose", "")
    return Preset(
        path.stem,
        path,
        env,
        config,
        **counts,
        validation_metric=metric,
        keep_validated=keep,
        ensemble=ensemble,
        bases=bases,
        purpose=purpose,
    )


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    return repr(value)


def describe(preset: Preset) -> str:
    """``preset`` resolved, as a standalone TOML file that loads to the same settings: every
    ``[env]`` option and ``[dqn]`` field and the ``[train]`` keys, each commented with the file
    that sets it (``default`` where none does; an option whose default is unset is a comment)."""
    files = (preset.path, *preset.bases)
    raw = [read_toml(f) for f in files]

    def origin(section: str, key: str) -> str:
        named = (f.name for f, data in zip(files, raw, strict=True) if key in data.get(section, {}))
        return next(named, "default")

    train = {name: getattr(preset, name) for name in TRAIN_KEYS}
    sections = {
        "env": {**OPTION_DEFAULTS, **preset.env},
        "dqn": asdict(preset.dqn),
        "train": train,
    }
    chain = " <- ".join(f.name for f in reversed(files))
    lines = [f"# preset {preset.name!r} resolved: {chain} (python -m marl_tsc.presets)"]
    for section, values in sections.items():
        lines += ["", f"[{section}]"]
        for key, value in values.items():
            where = origin(section, key)
            if value is None:
                lines.append(f"# {key}: unset ({where})")
            else:
                lines.append(f"{key} = {_toml_value(value)}  # {where}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc presets",
        description="Print presets resolved (what they extend applied), every key with its file.",
    )
    parser.add_argument("preset", nargs="*", help=f"names ({', '.join(available())}) or .toml paths")
    args = parser.parse_args(argv)
    if not args.preset:
        for name in available():
            print(f"{name:<8} {load_preset(name).purpose}")
        return 0
    for i, name in enumerate(args.preset):
        try:
            text = describe(load_preset(name))
        except (ValueError, FileNotFoundError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        print(("\n" if i else "") + text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
