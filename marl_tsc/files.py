"""Files: result files written atomically (a temporary file beside the target, then rename),
CSV read back, TOML read with clear errors, XML read compressed or not, and where the shipped
data lives."""

from __future__ import annotations

import csv
import glob
import gzip
import hashlib
import json
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from marl_tsc.locks import lock_folder, process_runs

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def parse_xml(path: Path | str) -> ET.ElementTree:
    """An XML file parsed, gzip-compressed or not, as SUMO reads ``.net.xml.gz`` and
    ``.rou.xml.gz`` beside plain files: the first two bytes decide. Raises ``ET.ParseError`` for
    XML that is not well-formed and for a compressed file that cannot be read."""
    with open(path, "rb") as stream:
        gzipped = stream.read(2) == b"\x1f\x8b"
    if not gzipped:
        return ET.parse(path)
    try:
        with gzip.open(path) as stream:
            return ET.parse(stream)
    except (OSError, EOFError) as err:
        raise ET.ParseError(f"a gzip file that cannot be read: {err}") from err


def atomic_write(path: Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)``, flush ``tmp`` to disk, then rename it to ``path``; a failure leaves
    ``path`` untouched and no temporary file behind. ``tmp`` is ``.NAME.PID.tmp`` beside
    ``path``; one a killed writer left (``kill -9`` skips the clean-up) is removed here."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        with tmp.open("rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except (OSError, RuntimeError) as err:
        failure = _write_failure(path, err)
        if failure is None:
            raise
        raise failure from err
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _write_failure(path: Path, err: BaseException) -> OSError | None:
    """A failed write as an OSError that names the file, the cause and the free space, with no
    library internals; None for an error that is not the file system's. torch's zip writer
    reports a full disk as ``RuntimeError: [enforce fail at inline_container.cc:...] unexpected
    pos``: it counts as the file system's."""
    if isinstance(err, RuntimeError) and not any(
        key in str(err) for key in ("inline_container", "PytorchStreamWriter", "unexpected pos")
    ):
        return None
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        free = None
    space = f"; {free} bytes free on its file system" if free is not None else ""
    if isinstance(err, OSError) and err.strerror:
        cause = err.strerror
    elif isinstance(err, OSError):
        cause = str(err)
    else:
        cause = "no space left on the device" if free is not None and free < 2**20 else "the write failed"
    message = (
        f"cannot write {path}: {cause}{space}; nothing was written there (the previous file, if any, is kept)"
    )
    return OSError(err.errno, message) if isinstance(err, OSError) and err.errno else OSError(message)


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files of ``path`` (:func:`atomic_write`'s ``.NAME.PID.tmp``) whose
    writing process no longer runs; returns those removed. Where it cannot tell (not POSIX) it
    keeps them."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        pid = tmp.name[len(path.name) + 2 : -len(".tmp")]
        if pid.isdigit() and not _process_runs(int(pid)):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _process_runs(pid: int) -> bool:
    return pid == os.getpid() or process_runs(pid)


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_json(path: Path, data: Any) -> Path:
    return write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def write_csv(path: Path, rows: Sequence[dict], columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` to ``path`` atomically; the columns are ``columns`` or every key of the
    rows in the order first seen (a row without one leaves its cell empty)."""
    columns = list(columns or dict.fromkeys(key for row in rows for key in row))

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)

    return atomic_write(path, write)


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file with a header (e.g. one :func:`write_csv` wrote), as strings."""
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file as a dict; FileNotFoundError / ValueError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"file not found: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path} is not valid TOML: {err}") from err


_PACKAGE = Path(__file__).resolve().parent
_SOURCE_LAYOUT = {"networks": "networks", "presets": "experiments/presets"}


def json_object(argument: str, text: str) -> dict[str, Any]:
    """The JSON object given on the command line to ``argument`` (e.g. a tuned baseline's options);
    ValueError naming the argument when the text is not a JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(
            f"{argument}: not JSON ({err}); expected an object, e.g. '{{\"upstream\": true}}'"
        ) from err
    if not isinstance(value, dict):
        raise ValueError(f"{argument}: expected a JSON object, got {text!r}")
    return value


def package_data(name: str) -> Path:
    """The folder of shipped data ``name`` (``"networks"`` or ``"presets"``): inside the
    installed package (``marl_tsc/data/<name>``, where the wheel puts it), else in the source
    tree's layout (``networks/``, ``experiments/presets/``)."""
    installed = _PACKAGE / "data" / name
    if installed.is_dir():
        return installed
    return _PACKAGE.parent / _SOURCE_LAYOUT[name]


def output_folder(path: Path, argument: str = "--out") -> Path:
    """``path`` as a folder results can be written into, created and locked for this process
    (:mod:`marl_tsc.locks`: one run per folder). Checked before any work starts: ValueError
    naming ``argument`` when it is a file or lies below one; :class:`~marl_tsc.locks.FolderInUse`
    when another process holds it."""
    path = Path(path)
    for folder in (path, *path.parents):
        if folder.exists() and not folder.is_dir():
            where = "is a file" if folder == path else f"lies below the file {folder}"
            raise ValueError(f"{argument} {path} {where}; expected a folder (or a path to create one)")
    return lock_folder(path, argument)


def file_digest(path: Path) -> str:
    """SHA-256 (16 hex digits) of a file's bytes: what a model's scenario is compared by."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
