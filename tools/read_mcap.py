#!/usr/bin/env python3
"""Read a foamflow recording with the Python `mcap` library and `mcap-protobuf-support`,
decoding every channel from the schemas stored in the file itself (no generated code), and
check each message's fields.

    python3 tools/read_mcap.py run.mcap [--json]

Prints the number of messages per topic and the iterations they cover; with --json one JSON
object on stdout. A file cut short (a killed run) is read up to its last complete chunk and
reported as truncated. Exit status: 0 if every check passed, 1 if a check failed, 2 if the file
cannot be read as MCAP at all.
"""
import argparse
import json
import math
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

SCHEMAS = {
    "/run": "foamflow.v1.RunInfo",
    "/frame": "foamflow.v1.Frame",
    "/forces": "foamflow.v1.Forces",
    "/solver": "foamflow.v1.SolverStats",
    "/events": "foamflow.v1.TopologyEvents",
    "/checkpoint": "foamflow.v1.Checkpoint",
}
NS_PER_ITERATION = 1_000_000_000


class Checks:
    def __init__(self):
        self.errors = []

    def fail(self, where, what):
        if len(self.errors) < 50:
            self.errors.append(f"{where}: {what}")

    def finite(self, where, name, values):
        if isinstance(values, float):
            values = [values]
        for v in values:
            if not math.isfinite(v):
                self.fail(where, f"{name} is not finite ({v})")
                return


def check_network(c, where, n):
    nv = len(n.vertex_x)
    for name in ("vertex_y", "vertex_kind", "vertex_boundary_coordinate"):
        if len(getattr(n, name)) != nv:
            c.fail(where, f"{name} has {len(getattr(n, name))} entries for {nv} vertices")
    nf = len(n.film_start)
    for name in ("film_end", "film_shift_x", "film_shift_y", "film_phi", "film_left", "film_right"):
        if len(getattr(n, name)) != nf:
            c.fail(where, f"{name} has {len(getattr(n, name))} entries for {nf} films")
    nb = len(n.bubble_id)
    for name in ("bubble_target_area", "bubble_side_count"):
        if len(getattr(n, name)) != nb:
            c.fail(where, f"{name} has {len(getattr(n, name))} entries for {nb} bubbles")
    if sum(n.bubble_side_count) != len(n.bubble_sides):
        c.fail(where, "bubble_side_count does not add up to the number of sides")
    if sum(1 for s in n.bubble_sides if s == 0) != len(n.contact_boundary):
        c.fail(where, "the contact sides and the contact arrays differ in number")
    if any(v >= nv for v in list(n.film_start) + list(n.film_end) + list(n.contact_from) + list(n.contact_to)):
        c.fail(where, "a vertex index is out of range")
    if any(b >= nb for b in list(n.film_left) + list(n.film_right)):
        c.fail(where, "a bubble index is out of range")
    if any(abs(s) > nf for s in n.bubble_sides):
        c.fail(where, "a side names no film")
    if any(abs(p) >= math.pi for p in n.film_phi):
        c.fail(where, "a film's phi is outside (-pi, pi)")
    if len(set(n.bubble_id)) != nb:
        c.fail(where, "bubble ids are not unique")
    c.finite(where, "vertex positions", list(n.vertex_x) + list(n.vertex_y))
    c.finite(where, "film_phi", n.film_phi)
    c.finite(where, "target areas", n.bubble_target_area)
    return nb


def check(c, topic, it, m):
    where = f"{topic} at iteration {it}"
    if topic != "/run" and m.iteration != it:
        c.fail(where, f"its iteration field is {m.iteration}, its log_time says {it}")
    if topic == "/run":
        if not m.program.startswith("foamflow") or m.command not in ("run", "relax"):
            c.fail(where, f"program {m.program!r}, command {m.command!r}")
        if not m.scene_toml:
            c.fail(where, "no scene text")
    elif topic == "/frame":
        nb = check_network(c, where, m.network)
        b = m.bubbles
        for name in ("area", "pressure", "centroid_x", "centroid_y", "sides"):
            if len(getattr(b, name)) != nb:
                c.fail(where, f"bubbles.{name} has {len(getattr(b, name))} entries for {nb} bubbles")
        if any(a <= 0 for a in b.area):
            c.fail(where, "a bubble area is not positive")
        c.finite(where, "bubble quantities", list(b.area) + list(b.pressure) + list(b.centroid_x) + list(b.centroid_y))
        if nb and abs(sum(b.pressure)) > 1e-9 * max(1.0, max(abs(p) for p in b.pressure)) * nb:
            c.fail(where, "the pressures do not have mean zero")
        c.finite(where, "energy", m.energy)
    elif topic == "/forces":
        values = [m.network.x, m.network.y, m.pressure_exact.x, m.pressure_exact.y, m.drag, m.lift, m.torque]
        c.finite(where, "a force", values)
        if abs(m.network.x + m.pressure_exact.x - m.drag) > 1e-9 * max(1.0, abs(m.drag)):
            c.fail(where, "drag is not network + exact pressure force")
        if abs(m.network.x + m.pressure_paper.x - m.drag_paper) > 1e-9 * max(1.0, abs(m.drag_paper)):
            c.fail(where, "the paper's drag is not network + paper pressure force")
        if m.HasField("momentum_residual") and abs(m.momentum_residual) > 1e-6 * max(1.0, abs(m.drag)):
            c.fail(where, f"momentum residual {m.momentum_residual}")
    elif topic == "/solver":
        c.finite(where, "a statistic", [m.force_residual, m.area_residual, m.energy, m.wall_seconds])
        if m.pieces < 1:
            c.fail(where, "pieces < 1")
    elif topic == "/events":
        if not m.events:
            c.fail(where, "an events message without events")
        for e in m.events:
            if e.kind not in (1, 2, 3, 4):
                c.fail(where, f"event kind {e.kind}")
            c.finite(where, "an event position", [e.position.x, e.position.y])
            if len(e.bubbles) not in (3, 4):
                c.fail(where, f"an event with {len(e.bubbles)} bubbles")
    elif topic == "/checkpoint":
        nb = check_network(c, where, m.network)
        if len(m.push_offsets) != nb or len(m.multipliers) != nb + 1:
            c.fail(where, "push offsets or multipliers do not fit the bubbles")
        for h in m.history:
            check_network(c, where + " (history)", h)


def read(path):
    """The file's messages, decoded, in file order: a list of (topic, schema name, message
    encoding, schema encoding, log_time, decoded), whether it is complete, and why reading stopped
    early (None if it did not)."""
    out = []
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise ValueError("not an MCAP file (no MCAP magic at its start)")
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # no footer: a file cut short
            summary = None
        complete = summary is not None and len(summary.chunk_indexes) > 0
        f.seek(0)
        cut = None
        # Linear reading in file order works for complete files and for files cut short (it
        # stops at the first incomplete record, after the last complete chunk).
        linear = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for schema, channel, message, decoded in linear.iter_decoded_messages(log_time_order=False):
                out.append(
                    (channel.topic, schema.name, channel.message_encoding, schema.encoding, message.log_time, decoded)
                )
        except Exception as e:  # the end of a file cut short
            if complete:
                raise
            cut = f"{type(e).__name__}: {e}"
    return out, complete, cut


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args()
    try:
        messages, complete, cut = read(args.file)
    except Exception as e:
        print(f"error: cannot read {args.file} as MCAP: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    c = Checks()
    topics = {}
    for i, (topic, schema, encoding, schema_encoding, log_time, m) in enumerate(messages):
        expected = SCHEMAS.get(topic)
        if expected is None:
            c.fail(topic, "unknown topic")
            continue
        if schema != expected or encoding != "protobuf" or schema_encoding != "protobuf":
            c.fail(topic, f"schema {schema!r} ({schema_encoding}), message encoding {encoding!r}")
        if (topic == "/run") != (i == 0):
            c.fail(topic, "/run must be the first message and only it")
        if log_time % NS_PER_ITERATION:
            c.fail(topic, f"log_time {log_time} is not a whole iteration")
        it = log_time // NS_PER_ITERATION
        check(c, topic, it, m)
        t = topics.setdefault(topic, {"count": 0, "first": it, "last": it})
        t["count"] += 1
        t["last"] = max(t["last"], it)
    if "/run" not in topics:
        c.fail(args.file, "no /run message")
    result = {"file": args.file, "complete": complete, "cut": cut, "topics": topics, "errors": c.errors}
    if args.json:
        print(json.dumps(result))
    else:
        state = "complete" if complete else f"truncated ({cut or 'no summary'})"
        print(f"{args.file}: {state}, {len(messages)} messages")
        for topic, t in topics.items():
            print(f"  {topic:12} {t['count']:7} messages, iterations {t['first']}..{t['last']}")
        for e in c.errors:
            print(f"  check failed: {e}")
    return 1 if c.errors else 0


if __name__ == "__main__":
    sys.exit(main())
