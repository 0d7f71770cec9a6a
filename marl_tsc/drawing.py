"""Frames of a simulation drawn from SUMO's geometry, with no X server (``render_mode="rgb_array"``).

The network's lanes (their ``shape`` polylines in the ``.net.xml``, metres) are drawn once in
grey; every frame adds the vehicles (dots at their positions) and, at the stop line of every
controlled link, the signal it shows (green ``G``/``g``, yellow ``y``, red ``r``/``u``, other
states grey). Matplotlib's Agg canvas rasterises it: no display, no sumo-gui, the same libsumo
simulation as without rendering.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from marl_tsc.files import parse_xml
from marl_tsc.topology import Network

COLOURS = {"G": "#00b300", "g": "#00b300", "y": "#ffcc00", "Y": "#ffcc00", "r": "#d40000", "u": "#ff8000"}
OTHER = "#888888"


def lane_shapes(net_file: Path) -> dict[str, np.ndarray]:
    """Every lane's polyline, (points, 2) in metres, internal lanes included."""
    shapes = {}
    for lane in parse_xml(net_file).getroot().iter("lane"):
        points = [tuple(float(v) for v in p.split(",")[:2]) for p in (lane.get("shape") or "").split()]
        if len(points) >= 2:
            shapes[lane.get("id", "")] = np.array(points)
    return shapes


class NetworkDrawing:
    """Draws frames of ``network``; :meth:`frame` returns (height, width, 3) uint8.

    Args:
        network: the network (its signalised junctions' links place the signal marks).
        size: frame size in pixels (width, height); the network is fitted with a 5% margin.
    """

    def __init__(self, network: Network, size: tuple[int, int] = (640, 640)) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        shapes = lane_shapes(network.path)
        self.figure = Figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.figure)
        axes = self.figure.add_axes((0, 0, 1, 1))
        axes.set_axis_off()
        axes.set_aspect("equal")
        self.figure.set_facecolor("white")
        axes.add_collection(LineCollection(list(shapes.values()), colors="#c8c8c8", linewidths=3))
        points = np.concatenate(list(shapes.values()))
        low, high = points.min(axis=0), points.max(axis=0)
        margin = 0.05 * float(max(high - low)) + 1.0
        axes.set_xlim(low[0] - margin, high[0] + margin)
        axes.set_ylim(low[1] - margin, high[1] + margin)
        # one mark per controlled link, at the end of its incoming lane (the stop line)
        self.marks: list[tuple[str, int]] = []
        places = []
        for tls, junction in network.junctions.items():
            for link in junction.links:
                shape = shapes.get(link.from_lane)
                if shape is not None:
                    self.marks.append((tls, link.index))
                    places.append(shape[-1])
        self.signals = axes.scatter(*np.array(places or [[0.0, 0.0]]).T, s=30, marker="s", zorder=3)
        self.vehicles = axes.scatter([], [], s=12, c="#1f4e9c", zorder=4)

    def frame(self, positions: np.ndarray, states: dict[str, str]) -> np.ndarray:
        """The frame for vehicles at ``positions`` (n, 2) metres and signal ``states`` by light."""
        self.vehicles.set_offsets(np.asarray(positions, dtype=float).reshape(-1, 2))
        colours = [COLOURS.get(states.get(tls, "")[index : index + 1], OTHER) for tls, index in self.marks]
        self.signals.set_color(colours or [OTHER])
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
