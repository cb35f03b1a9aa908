"""Reading foamflow recordings (MCAP, schema foamflow.v1) with the `mcap` library only: the
protobuf types are decoded from the descriptors embedded in the file, nothing of foamflow's is
imported."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

from mcap.reader import NonSeekingReader
from mcap_protobuf.decoder import DecoderFactory


@dataclass
class Run:
    path: str
    info: object = None  # foamflow.v1.RunInfo
    iterations: list = field(default_factory=list)
    network_drag: list = field(default_factory=list)
    network_lift: list = field(default_factory=list)
    pressure_drag: list = field(default_factory=list)
    pressure_lift: list = field(default_factory=list)
    drag: list = field(default_factory=list)
    lift: list = field(default_factory=list)
    torque: list = field(default_factory=list)
    # Iterations of the /solver messages (one per push iteration) and the /events messages.
    solver_iterations: list = field(default_factory=list)
    events: list = field(default_factory=list)  # foamflow.v1.TopologyEvents
    truncated: str | None = None

    def after(self, name: str, transient: int | None = None) -> list[float]:
        """Values of a force series at iterations > transient (default: the scene's)."""
        t = self.info.transient if transient is None else transient
        return [v for i, v in zip(self.iterations, getattr(self, name)) if i > t]

    def obstacle_height(self) -> float:
        """Extent of the obstacle across the flow (y), from its outline pieces."""
        ys = []
        for piece in self.info.obstacle.outline:
            if piece.HasField("segment"):
                ys += [getattr(piece.segment, "from").y, piece.segment.to.y]
            else:
                a = piece.arc
                n = max(8, int(abs(a.sweep) / 0.01))
                ys += [a.centre.y + a.radius * math.sin(a.start_angle + a.sweep * k / n) for k in range(n + 1)]
        return max(ys) - min(ys)

    def bubble_diameter(self) -> float:
        """Diameter of a disc of one bubble's area (A_obstacle / area ratio)."""
        ob = self.info.obstacle
        area = ob.area / ob.area_ratio
        return math.sqrt(4.0 * area / math.pi)


def _messages(path: str, topics: list[str]):
    """(topic, decoded message) of `topics` in file order, read linearly so that a file cut
    short (no summary) gives every message before the cut; a read error propagates."""
    try:
        f = open(path, "rb")
    except OSError as e:
        raise SystemExit(f"error: cannot read {path}: {e}")
    with f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, m in reader.iter_decoded_messages(topics=topics, log_time_order=False):
            yield channel.topic, m


def read_run(path: str) -> Run:
    """The /run message and every /forces, /solver and /events message of a recording; a
    truncated file gives what could be read (`truncated` says why it stopped)."""
    run = Run(path)
    messages = _messages(path, ["/run", "/forces", "/solver", "/events"])
    try:
        for topic, m in messages:
            if topic == "/run":
                run.info = m
                continue
            if topic == "/solver":
                run.solver_iterations.append(m.iteration)
                continue
            if topic == "/events":
                run.events.append(m)
                continue
            run.iterations.append(m.iteration)
            run.network_drag.append(m.network.x)
            run.network_lift.append(m.network.y)
            run.pressure_drag.append(m.pressure_exact.x)
            run.pressure_lift.append(m.pressure_exact.y)
            run.drag.append(m.drag)
            run.lift.append(m.lift)
            run.torque.append(m.torque)
    except Exception as e:  # a cut or corrupt file: keep what was read
        run.truncated = f"{type(e).__name__}: {e}"
    if run.info is None:
        why = f" ({run.truncated})" if run.truncated else ""
        raise SystemExit(f"error: {path}: no /run message could be read: not a foamflow recording?{why}")
    return run


def frames(path: str):
    """The recording's /frame messages (foamflow.v1.Frame) in file order, one at a time, so that
    memory does not grow with the run; a cut or corrupt file ends them early with a warning on
    stderr."""
    try:
        for _topic, m in _messages(path, ["/frame"]):
            yield m
    except SystemExit:
        raise
    except Exception as e:  # a cut or corrupt file: the frames before the damage
        print(f"warning: {path}: the frames stop early ({type(e).__name__}: {e})", file=sys.stderr)


def mean_std(x: list[float]) -> tuple[float, float]:
    n = len(x)
    m = sum(x) / n
    s = math.sqrt(sum((v - m) ** 2 for v in x) / (n - 1)) if n > 1 else 0.0
    return m, s
