"""Run SUMO's ``netconvert`` on plain XML; build and cache networks from layout graphs."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import networkx as nx

from generators.plain_xml import write_plain_xml

NETCONVERT_OPTIONS = (
    "--no-turnarounds",
    "true",
    "--offset.disable-normalization",
    "true",
    "--tls.default-type",
    "static",
    "--no-warnings",
    "true",
)


class NetconvertError(RuntimeError):
    """netconvert failed; the message carries netconvert's own output."""


def netconvert_binary() -> Path:
    """Path of the netconvert executable: SUMO_HOME/bin, the eclipse-sumo wheel, or PATH.

    (libsumo points SUMO_HOME at its data-only wheel when it is imported first, so SUMO_HOME alone
    is not enough.)"""
    candidates = []
    if os.environ.get("SUMO_HOME"):
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / "netconvert")
    try:
        import sumo  # the eclipse-sumo wheel

        candidates.append(Path(sumo.SUMO_HOME) / "bin" / "netconvert")
    except ImportError:
        pass
    for candidate in candidates:
        if candidate.exists():
            return candidate
    found = shutil.which("netconvert")
    if found is None:
        raise NetconvertError(
            f"netconvert not found in {[str(c.parent) for c in candidates]} nor on PATH; install eclipse-sumo"
        )
    return Path(found)


def sumo_version() -> str:
    """Version string of the netconvert in use (part of the cache key)."""
    out = subprocess.run([str(netconvert_binary()), "--version"], capture_output=True, text=True, check=False)
    return out.stdout.splitlines()[0].strip() if out.stdout else "unknown"


def run_netconvert(plain: dict[str, Path], net_file: Path) -> Path:
    """netconvert the plain XML files into ``net_file``; raises NetconvertError with its message."""
    cmd = [
        str(netconvert_binary()),
        "--node-files",
        str(plain["nodes"]),
        "--edge-files",
        str(plain["edges"]),
        "--connection-files",
        str(plain["connections"]),
        *NETCONVERT_OPTIONS,
        "--output-file",
        str(net_file),
    ]
    result = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if result.returncode != 0 or not net_file.exists():
        message = (result.stderr or result.stdout).strip()
        raise NetconvertError(f"netconvert failed for {plain['nodes'].parent}: {message}")
    _strip_header(net_file)
    return net_file


def _strip_header(net_file: Path) -> None:
    """Remove netconvert's leading comment (it holds the date and absolute input paths), so the
    output is a deterministic function of the inputs and committed files do not churn."""
    text = net_file.read_text(encoding="utf-8")
    start = text.find("<!--")
    end = text.find("-->", start)
    if start != -1 and end != -1 and text[:start].strip().startswith("<?xml"):
        text = text[:start] + text[end + 3 :].lstrip("\n")
    net_file.write_text(text, encoding="utf-8")


def build_network(graph: nx.Graph, out_dir: Path, stem: str) -> Path:
    """Write plain XML for ``graph`` and netconvert it to ``out_dir/{stem}.net.xml``.

    The net file is written to a temporary name first and renamed, so a failed build leaves no
    half-written network behind.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    plain = write_plain_xml(graph, out_dir, stem)
    final = out_dir / f"{stem}.net.xml"
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        staged = run_netconvert(plain, Path(tmp) / final.name)
        os.replace(staged, final)
    return final


def cache_dir() -> Path:
    """Where generated networks are cached: $MARL_TSC_CACHE or ~/.cache/marl_tsc."""
    return Path(os.environ.get("MARL_TSC_CACHE", Path.home() / ".cache" / "marl_tsc"))


def cached_network(graph: nx.Graph, stem: str) -> Path:
    """Build ``graph`` once per (plain XML, SUMO version) and return the cached ``.net.xml``."""
    with tempfile.TemporaryDirectory() as tmp:
        plain = write_plain_xml(graph, Path(tmp), stem)
        digest = hashlib.sha256(sumo_version().encode())
        for key in sorted(plain):
            digest.update(plain[key].read_bytes())
    folder = cache_dir() / "networks" / f"{stem}-{digest.hexdigest()[:16]}"
    net_file = folder / f"{stem}.net.xml"
    if not net_file.exists():
        build_network(graph, folder, stem)
    return net_file
