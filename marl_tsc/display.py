"""A virtual X display for headless sumo-gui frames (``render_mode="rgb_array"``).

When ``DISPLAY`` is unset, :func:`ensure_display` starts ``Xvfb`` on a free display number, points
``DISPLAY`` at it for this process and the sumo-gui it launches, and stops it at exit.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import time
from pathlib import Path

XVFB_HINT = "install Xvfb (Debian/Ubuntu: apt-get install xvfb) or set DISPLAY to a running X server"


class DisplayError(RuntimeError):
    """No display is available and none can be started; the message says what to install."""


def ensure_display(screen: str = "1280x1024x24", timeout_s: float = 10.0) -> str:
    """The ``DISPLAY`` to use: the current one, else a new Xvfb server's."""
    if os.environ.get("DISPLAY"):
        return os.environ["DISPLAY"]
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise DisplayError(f"rgb_array frames need a display and Xvfb was not found: {XVFB_HINT}")
    number = next(n for n in range(99, 1000) if not Path(f"/tmp/.X{n}-lock").exists())
    process = subprocess.Popen(
        [xvfb, f":{number}", "-screen", "0", screen, "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    atexit.register(process.terminate)
    socket = Path(f"/tmp/.X11-unix/X{number}")
    deadline = time.monotonic() + timeout_s
    while not socket.exists():
        if process.poll() is not None or time.monotonic() > deadline:
            process.terminate()
            raise DisplayError(f"Xvfb did not start on :{number} within {timeout_s:g} s; {XVFB_HINT}")
        time.sleep(0.05)
    os.environ["DISPLAY"] = f":{number}"
    return os.environ["DISPLAY"]
