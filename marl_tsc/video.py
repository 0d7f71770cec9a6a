"""Episode videos as animated GIFs, written with Pillow (matplotlib's own dependency): no X
server, no ffmpeg. Frames come from ``env.render()`` with ``render_mode="rgb_array"``
(:mod:`marl_tsc.drawing`), so any training or evaluation loop can record on a headless machine.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from marl_tsc.files import atomic_write


def write_gif(path: Path, frames: Sequence[np.ndarray], fps: float = 5.0) -> Path:
    """Write ``frames`` (each (height, width, 3) uint8) to ``path`` as a looping GIF playing
    ``fps`` frames per second (one frame per decision step: fps 5 at delta 10 s plays 50
    simulated seconds per second); atomically, like every result file."""
    if len(frames) == 0:
        raise ValueError(f"{path}: no frames to write (render_mode='rgb_array' gives them)")
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    milliseconds = max(20, round(1000 / fps))

    def write(tmp: Path) -> None:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=milliseconds, loop=0
        )

    return atomic_write(Path(path), write)
