#!/usr/bin/env python3
"""Read a foamflow recording with the Python `mcap` library and `mcap-protobuf-support`,
decoding every channel from the schemas stored in the file itself (no generated code), and
check each message's fields.

    python3 tools/read_mcap.py run.mcap [--json]

Prints the number of messages per topic and the iterations they cover; with --json one JSON
object on stdout. A file cut short (a killed run) is read up to its last complete chunk and
reported as truncated; a damaged one (a chunk failing its CRC, a record that does not parse) is
read up to the damage, keeping the messages before it and never one of a failing chunk. Damage
after the data (summary, footer) keeps every message, but the file is not complete. Channels are
checked before their messages are decoded, as foamflow's own reader does: a foamflow topic with
another schema or encoding is a failed check; another topic is ignored with a note. Exit status:
0 if every check passed, 1 if a check failed, 2 if the file cannot be read as MCAP at all.
"""
import argparse
import dataclasses
import json
import math
import sys
import zlib
from io import BytesIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import breakup_chunk, get_chunk_data_stream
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
MAGIC = b"\x89MCAP0\r\n"
# The largest record read, as foamproto's reader: a larger length is damage.
RECORD_LIMIT = 1 << 30
# The footer record: opcode, length, summary start, summary offset start, summary CRC.
FOOTER_LEN = 1 + 8 + 8 + 8 + 4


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
            hb = check_network(c, where + " (history)", h.network)
            if len(h.multipliers) != hb + 1:
                c.fail(where, "an earlier equilibrium's multipliers do not fit its bubbles")
            c.finite(where, "an earlier equilibrium's multiplier", list(h.multipliers))


class NotFoamflow(Exception):
    """A channel that is not what a foamflow recording has there: nothing of it is decoded."""


def check_channel(channel, schema):
    """None for a channel of the schema, a note for another topic (ignored); NotFoamflow for a
    foamflow topic with another schema or encoding, or a foamflow message type on another topic
    (crates/foamproto `check_channel`, the same rule)."""
    name = schema.name if schema else ""
    schema_encoding = schema.encoding if schema else ""
    found = f"schema `{name}` (schema encoding `{schema_encoding}`, message encoding `{channel.message_encoding}`)"
    expected = SCHEMAS.get(channel.topic)
    if expected is not None:
        if (name, schema_encoding, channel.message_encoding) != (expected, "protobuf", "protobuf"):
            raise NotFoamflow(f"the channel `{channel.topic}` carries {found}, not schema `{expected}` (protobuf)")
        return None
    if name in SCHEMAS.values():
        raise NotFoamflow(f"the channel `{channel.topic}` carries {found}, a message type of another topic")
    return f"the channel `{channel.topic}` ({found}) is not a foamflow topic: ignored"


class Cut(Exception):
    """Why the reading stops before the end of a complete file."""


class WholeFields(ReadDataStream):
    """A record's fields, each read whole: the mcap library slices a field whose length prefix
    runs past the record's end to what is left, which would take a chunk whose records length
    was damaged as sound (foamproto's reader calls that a length beyond the record's end)."""

    def read(self, length):
        data = super().read(length)
        if len(data) != length:
            raise Cut("the file is damaged: a field's length runs beyond its record's end")
        return data


# The records a data section holds, parsed by the mcap library (a Message takes its length).
DATA_RECORDS = {
    Opcode.HEADER: Header,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.MESSAGE: Message,
    Opcode.CHUNK: Chunk,
    Opcode.MESSAGE_INDEX: MessageIndex,
    Opcode.ATTACHMENT: Attachment,
    Opcode.METADATA: Metadata,
    Opcode.DATA_END: DataEnd,
}


def data_records(data):
    """The records of the data section, in file order, as (opcode, parsed record, its body, end
    offset), the framing done here, as foamproto's reader does it: a record of a kind no data
    section holds, or whose fields do not fill it exactly, is damage (skipping it could skip a chunk
    whose opcode or length was damaged, and the messages after it would no longer be a prefix)."""
    at = len(MAGIC)
    while True:
        if at + 9 > len(data):
            raise Cut("the file is truncated after its last complete record: no summary and footer (the run did not close it)"
                      if at == len(data) else "the file is truncated (a run killed while writing, or a copy cut short)")
        opcode, length = data[at], int.from_bytes(data[at + 1 : at + 9], "little")
        if length > RECORD_LIMIT:
            raise Cut(f"a damaged length: a record of {length} bytes, more than the limit of {RECORD_LIMIT}")
        end = at + 9 + length
        if end > len(data):
            raise Cut("the file is truncated (a run killed while writing, or a copy cut short)")
        kind = DATA_RECORDS.get(opcode)
        if kind is None:
            raise Cut(f"the file is damaged: a record of opcode {opcode:#04x}, which no data section holds")
        stream = WholeFields(BytesIO(data[at + 9 : end]))
        try:
            record = kind.read(stream, length) if kind is Message else kind.read(stream)
        except Cut:
            raise
        except Exception as e:
            raise Cut(f"the file is damaged: a record of opcode {opcode:#04x}: {type(e).__name__}: {e}")
        if stream.count != length:
            raise Cut(f"the file is damaged: a record of opcode {opcode:#04x} does not fill its length")
        yield opcode, record, data[at + 9 : end], end
        at = end
        if opcode == Opcode.DATA_END:
            return


def chunk_records(chunk):
    """A chunk's records, once its CRC checks (none of them otherwise)."""
    try:
        stream, length = get_chunk_data_stream(chunk)
        content = stream.read(length)
    except Exception as e:
        raise Cut(f"the file is damaged: a chunk: {type(e).__name__}: {e}")
    computed = zlib.crc32(content)
    if chunk.uncompressed_crc != 0 and computed != chunk.uncompressed_crc:
        raise Cut(
            f"a chunk fails its CRC check (stored {chunk.uncompressed_crc:#010x}, computed {computed:#010x}): its messages are not used"
        )
    try:
        return breakup_chunk(dataclasses.replace(chunk, compression="", data=content))
    except Exception as e:
        raise Cut(f"the file is damaged: a chunk's records: {type(e).__name__}: {e}")


def summary_problem(data, data_end_at):
    """Why what follows the data section (summary, footer, end magic) is unsound, or None."""
    at = len(data) - len(MAGIC) - FOOTER_LEN
    if at < data_end_at or data[-len(MAGIC) :] != MAGIC or data[at] != Opcode.FOOTER:
        return "the file is truncated or damaged after its data: no footer and end magic where they belong"
    footer = Footer.read(ReadDataStream(BytesIO(data[at + 9 : at + FOOTER_LEN])))
    if footer.summary_crc != 0:
        computed = zlib.crc32(data[data_end_at : at + FOOTER_LEN - 4])
        if computed != footer.summary_crc:
            return f"the summary fails its CRC check (stored {footer.summary_crc:#010x}, computed {computed:#010x})"
    if footer.summary_start != data_end_at:
        return "the footer does not point at the summary"
    # A chunk index in the summary (its records are framed like the data section's).
    at_record, indexes = data_end_at, 0
    while at_record + 9 <= at:
        opcode, length = data[at_record], int.from_bytes(data[at_record + 1 : at_record + 9], "little")
        indexes += opcode == Opcode.CHUNK_INDEX
        at_record += 9 + length
    if at_record != at:
        return "the summary's records do not reach the footer"
    return None if indexes else "the summary has no chunk index"


def read(path):
    """The file's messages in file order, as (topic, log_time, decoded), and how the reading
    ended: a dict with `messages`, `complete` (whole and sound), `data_complete` (every message
    read), `cut` (why not complete, or None), `notes` (ignored channels) and `schema_error`."""
    with open(path, "rb") as f:
        data = f.read()
    if data[: len(MAGIC)] != MAGIC:
        raise ValueError("not an MCAP file (no MCAP magic at its start)")
    out, notes = [], []
    result = {"messages": out, "complete": False, "data_complete": False, "cut": None, "notes": notes}
    result["schema_error"] = None
    schemas, channels, decoders, ignored = {}, {}, {}, set()
    factory = DecoderFactory()

    def take(record):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
            note = check_channel(record, schemas.get(record.schema_id))
            if note is not None:
                notes.append(note)
                ignored.add(record.id)
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise Cut(f"the file is damaged: a message of the unknown channel {record.channel_id}")
            if channel.id in ignored:
                return
            if channel.id not in decoders:
                decoders[channel.id] = factory.decoder_for(channel.message_encoding, schemas[channel.schema_id])
            try:
                decoded = decoders[channel.id](record.data)
            except Exception as e:
                raise Cut(f"a `{channel.topic}` message (log_time {record.log_time} ns) cannot be decoded: {e}")
            out.append((channel.topic, record.log_time, decoded))

    damaged_attachment = None
    try:
        for opcode, record, body, end in data_records(data):
            if isinstance(record, Attachment):
                # Its CRC (the record's last 4 bytes) covers the rest of it; the attachment is
                # not used here, but a damaged one leaves the file incomplete, as foamproto says.
                stored = int.from_bytes(body[-4:], "little")
                if stored != 0 and zlib.crc32(body[:-4]) != stored and damaged_attachment is None:
                    damaged_attachment = record.name
            elif isinstance(record, Chunk):
                # Parsed and checked whole before any of its messages is taken.
                for r in chunk_records(record):
                    take(r)
            elif isinstance(record, DataEnd):
                computed = zlib.crc32(data[: end - 13])  # everything before the data end record
                if record.data_section_crc != 0 and computed != record.data_section_crc:
                    result["data_complete"] = True
                    raise Cut(
                        f"the data section fails its CRC check (stored {record.data_section_crc:#010x}, computed {computed:#010x}): a record outside the chunks (metadata, attachment) is damaged"
                    )
                result["data_complete"] = True
                problem = summary_problem(data, end)
                if problem is not None:
                    raise Cut(f"the summary section is damaged or cut short: {problem}")
                if damaged_attachment is not None:
                    raise Cut(
                        f"the attachment `{damaged_attachment}` fails its CRC check: it is left out (every message was read)"
                    )
                result["complete"] = True
            else:
                take(record)
    except NotFoamflow as e:
        result["schema_error"] = result["cut"] = str(e)
    except Cut as e:
        result["cut"] = str(e)
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args()
    try:
        r = read(args.file)
    except Exception as e:
        print(f"error: cannot read {args.file} as MCAP: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    c = Checks()
    if r["schema_error"]:
        c.fail(args.file, r["schema_error"])
    topics = {}
    for i, (topic, log_time, m) in enumerate(r["messages"]):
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
    n = len(r["messages"])
    result = {
        "file": args.file,
        "complete": r["complete"],
        "data_complete": r["data_complete"],
        "cut": r["cut"],
        "messages": n,
        "notes": r["notes"],
        "topics": topics,
        "errors": c.errors,
    }
    if args.json:
        print(json.dumps(result))
    else:
        if r["complete"]:
            state = f"complete, {n} messages"
        elif r["data_complete"]:
            state = f"INCOMPLETE, all {n} messages read: {r['cut']}"
        else:
            state = f"INCOMPLETE, read {n} messages before the reading stopped: {r['cut']}"
        print(f"{args.file}: {state}")
        for note in r["notes"]:
            print(f"  note: {note}")
        for topic, t in topics.items():
            print(f"  {topic:12} {t['count']:7} messages, iterations {t['first']}..{t['last']}")
        for e in c.errors:
            print(f"  check failed: {e}")
    return 1 if c.errors else 0


if __name__ == "__main__":
    sys.exit(main())
