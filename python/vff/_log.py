"""Reading a run log (MCAP, as written by ``vff.run(sc, record=path)``) into DataFrames.

The log's messages are Foxglove well-known schemas encoded as protobuf (see the Rust module
``vff_io::record``); logs written before that, with the same schemas encoded as JSON, read
the same. :func:`read_log` turns each topic into one DataFrame with the log time and the
fields worth analysing, flattened:

========================  =================================================================
topic                     columns
========================  =================================================================
``/robot/pose``           ``log_time, t, x, y, theta``
``/tf``                   ``log_time, t, parent, child, x, y, theta``
``/robot/path``           ``log_time, t, poses`` (an ``(n, 3)`` array of x, y, theta)
``/sonar``                ``log_time, t, x, y, bearing, range, intensity, echo``, one row
                          per reading (a ring's scan is split into its rays)
``/grid``                 ``log_time, t, width, height, cell_size, origin_x, origin_y, data,
                          occupancy`` (``data``: the CVs, a ``(height, width)`` uint8 array,
                          row 0 = lowest y; ``occupancy``: when the grid keeps evidence
                          (``grid.update = "bayes"``, ``grid.source = "truth"``) an int8
                          array of the same shape, -1 for an unknown cell, else the
                          probability that it is occupied in percent, 0..100; None for
                          other runs and older logs)
``/events``               ``log_time, t, level, message``
``/forces``               ``log_time, t, repulsive_x, repulsive_y, attractive_x,
                          attractive_y, resultant_x, resultant_y``
``/vfh``                  ``log_time, t, x, y, direction, masked, primary`` (VFH+ runs:
                          ``masked`` a bool array per sector, True = blocked; ``primary``
                          the primary histogram; ``direction`` the chosen one, NaN: none)
other topics              ``log_time, t, message`` (the decoded message as a dict)
========================  =================================================================

Times are seconds. ``theta`` and ``bearing`` are yaw angles in radians from the
quaternions. A sonar ``range`` beyond the sensor's maximum range means no echo (``echo``
is then ``False``); ``intensity`` is 1 for a fresh reading, 0 for no echo, and the
extrapolated weight for a reading re-published at the end of a scan cycle.

Each DataFrame's ``attrs`` holds ``schema`` (the schema name) and ``metadata`` (the
``vff`` metadata record: versions, settings and the scenario text when recorded).
"""

from __future__ import annotations

import base64
import json
import math
import os
import warnings
from collections.abc import Callable, Mapping
from typing import Any, BinaryIO

import numpy as np
import pandas as pd

__all__ = ["read_log"]

Json = dict[str, Any]


def _stamp(msg: Mapping[str, Any], log_time: float) -> float:
    ts = msg.get("timestamp")
    if isinstance(ts, Mapping) and "sec" in ts and "nsec" in ts:
        return float(ts["sec"]) + 1e-9 * float(ts["nsec"])
    return log_time


def _num(v: Any) -> float:
    """A JSON number as a float (``null``, written for NaN and infinities, as NaN)."""
    return float(v) if isinstance(v, (int, float)) else math.nan


def _yaw(q: Mapping[str, Any]) -> float:
    """Yaw (rad) of a quaternion ``{x, y, z, w}``."""
    x, y, z, w = (_num(q.get(k, 0.0)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _pose(p: Mapping[str, Any]) -> tuple[float, float, float]:
    pos = p.get("position", {})
    return _num(pos.get("x")), _num(pos.get("y")), _yaw(p.get("orientation", {}))


def _pose_row(msg: Json, t: float, meta: Json) -> Json:
    x, y, th = _pose(msg.get("pose", {}))
    return {"t": t, "x": x, "y": y, "theta": th}


def _tf_row(msg: Json, t: float, meta: Json) -> Json:
    tr = msg.get("translation", {})
    return {
        "t": t,
        "parent": str(msg.get("parent_frame_id", "")),
        "child": str(msg.get("child_frame_id", "")),
        "x": _num(tr.get("x")),
        "y": _num(tr.get("y")),
        "theta": _yaw(msg.get("rotation", {})),
    }


def _path_row(msg: Json, t: float, meta: Json) -> Json:
    poses = [_pose(p) for p in msg.get("poses", [])]
    return {"t": t, "poses": np.array(poses, dtype=float).reshape(-1, 3)}


def _sonar_rows(msg: Json, t: float, meta: Json) -> list[Json]:
    """One row per reading in a ``LaserScan``.

    Two shapes occur. A single reading (the rotating sonar, a reading re-published as
    extrapolated, the ideal sensor's ray) is a fan symmetric about the scan pose's yaw, the
    beam's bearing, every ray carrying the same range. A whole firing of a ring or ideal
    sensor is one scan from ``start_angle`` to ``end_angle`` about the robot's pose, ray
    ``k`` at ``start + k (end - start) / (n - 1)``: one reading per ray.
    """
    x, y, yaw = _pose(msg.get("pose", {}))
    ranges = [_num(r) for r in msg.get("ranges", [])]
    intensities = [_num(i) for i in msg.get("intensities", [])]
    intensities += [math.nan] * (len(ranges) - len(intensities))
    start = _num(msg.get("start_angle", 0.0))
    end = _num(msg.get("end_angle", 0.0))
    max_range = meta.get("sensor.max_range")
    limit = float(max_range) if max_range is not None else math.inf

    def row(bearing: float, rng: float, intensity: float) -> Json:
        return {
            "t": t,
            "x": x,
            "y": y,
            "bearing": math.atan2(math.sin(bearing), math.cos(bearing)),
            "range": rng,
            "intensity": intensity,
            "echo": bool(rng <= limit),
        }

    if not ranges:
        return []
    if len(ranges) == 1 or abs(start + end) < 1e-6:
        # A fan across one beam: the sonar cannot tell where in its cone the echo came from.
        mid = len(ranges) // 2
        return [row(yaw, ranges[mid], intensities[0])]
    step = (end - start) / (len(ranges) - 1)
    return [row(yaw + start + k * step, r, i) for k, (r, i) in enumerate(zip(ranges, intensities))]


def _grid_row(msg: Json, t: float, meta: Json) -> Json:
    """A ``foxglove.Grid``: each field taken by its name and offset, stepping by
    ``cell_stride``. ``data`` is the ``cv`` field (else the first); ``occupancy`` the
    ``occupancy`` field (int8, -1 unknown, else percent) of a grid that keeps evidence, None
    when the message has none (a log before it, or an axis or cone run)."""
    width = int(msg.get("column_count", 0))
    row_stride = int(msg.get("row_stride", width))
    cell_stride = int(msg.get("cell_stride", 1))
    fields = [f for f in msg.get("fields", []) if isinstance(f, Mapping)]
    by_name = {str(f.get("name", "")): f for f in fields}
    raw = msg.get("data", b"")
    raw = np.frombuffer(
        raw if isinstance(raw, (bytes, bytearray)) else base64.b64decode(raw), dtype=np.uint8
    )
    height = len(raw) // row_stride if row_stride > 0 else 0
    rows = raw[: height * row_stride].reshape(height, row_stride)

    def field(f: Mapping[str, Any] | None) -> np.ndarray:
        offset = int(f.get("offset", 0) or 0) if f is not None else 0
        return rows[:, offset : offset + width * cell_stride : cell_stride][:, :width].copy()

    cv = by_name.get("cv", fields[0] if fields else None)
    occupancy = by_name.get("occupancy")
    cell = msg.get("cell_size", {})
    ox, oy, _ = _pose(msg.get("pose", {}))
    return {
        "t": t,
        "width": width,
        "height": height,
        "cell_size": _num(cell.get("x")),
        "origin_x": ox,
        "origin_y": oy,
        "data": field(cv),
        "occupancy": field(occupancy).view(np.int8) if occupancy is not None else None,
    }


def _events_row(msg: Json, t: float, meta: Json) -> Json:
    return {"t": t, "level": int(msg.get("level", 0)), "message": str(msg.get("message", ""))}


_FORCE_KEYS = tuple(
    f"{part}_{axis}" for part in ("repulsive", "attractive", "resultant") for axis in ("x", "y")
)


def _vfh_row(msg: Json, t: float, meta: Json) -> Json:
    """One row per ``/vfh`` scan: VFH+'s masked histogram as a bool array (True = blocked;
    range 1 m), the primary histogram (the intensities), and the chosen world direction (the
    sector drawn at 3 m; NaN when none)."""
    x, y, _ = _pose(msg.get("pose", {}))
    ranges = [_num(r) for r in msg.get("ranges", [])]
    n = len(ranges)
    start = _num(msg.get("start_angle", 0.0))
    end = _num(msg.get("end_angle", 0.0))
    step = (end - start) / (n - 1) if n > 1 else 0.0
    chosen = [k for k, r in enumerate(ranges) if r == 3.0]
    direction = start + chosen[0] * step if chosen else math.nan
    return {
        "t": t,
        "x": x,
        "y": y,
        "direction": math.atan2(math.sin(direction), math.cos(direction)),
        "masked": np.array([r == 1.0 for r in ranges], dtype=bool),
        "primary": np.array([_num(i) for i in msg.get("intensities", [])], dtype=float),
    }


def _forces_row(msg: Json, t: float, meta: Json) -> Json:
    row: Json = {"t": t, **{k: math.nan for k in _FORCE_KEYS}}
    for entity in msg.get("entities", []):
        for kv in entity.get("metadata", []):
            key = kv.get("key")
            if key in row and key != "t":
                try:
                    row[key] = float(kv.get("value"))
                except (TypeError, ValueError):
                    pass
    return row


def _raw_row(msg: Json, t: float, meta: Json) -> Json:
    return {"t": t, "message": msg}


Decoder = Callable[[Json, float, Json], list[Json]]


def _one(f: Callable[[Json, float, Json], Json]) -> Decoder:
    return lambda msg, t, meta: [f(msg, t, meta)]


_DECODERS: dict[str, Decoder] = {
    "/robot/pose": _one(_pose_row),
    "/tf": _one(_tf_row),
    "/robot/path": _one(_path_row),
    "/sonar": _sonar_rows,
    "/grid": _one(_grid_row),
    "/events": _one(_events_row),
    "/forces": _one(_forces_row),
    "/vfh": _one(_vfh_row),
}


def _proto_dict(msg: Any) -> Json:
    """A protobuf message as the dict its JSON twin decodes to: fields by their names, times
    and durations as ``{sec, nsec}``, enums as integers, bytes as bytes."""
    out: Json = {}
    for field in msg.DESCRIPTOR.fields:
        value = getattr(msg, field.name)
        repeated = getattr(field, "is_repeated", None)
        if repeated is None:
            repeated = field.label == field.LABEL_REPEATED
        sub = field.message_type
        if sub is not None and sub.full_name in ("google.protobuf.Timestamp", "google.protobuf.Duration"):
            convert: Callable[[Any], Any] = lambda v: {"sec": v.seconds, "nsec": v.nanos}
        elif sub is not None:
            convert = _proto_dict
        else:
            convert = lambda v: v
        out[field.name] = [convert(v) for v in value] if repeated else convert(value)
    return out


class _Protobuf:
    """Decodes the protobuf messages of a log, one message class per schema (from the
    schema's FileDescriptorSet, by ``mcap-protobuf-support``)."""

    def __init__(self, fspath: str) -> None:
        self.fspath = fspath
        self.factory: Any = None
        self.decoders: dict[int, Callable[[bytes], Any]] = {}

    def decode(self, schema: Any, channel: Any, data: bytes) -> Json:
        from . import VffError

        if schema is None:
            raise VffError(f"{self.fspath}: channel {channel.topic} has protobuf messages but no schema")
        decoder = self.decoders.get(schema.id)
        if decoder is None:
            if self.factory is None:
                try:
                    from mcap_protobuf.decoder import DecoderFactory
                except ImportError as e:
                    raise VffError(
                        f"{self.fspath}: reading protobuf run logs needs the "
                        "mcap-protobuf-support package (pip install 'vff[mcap]')"
                    ) from e
                self.factory = DecoderFactory()
            found = self.factory.decoder_for(channel.message_encoding, schema)
            if found is None:
                raise VffError(
                    f"{self.fspath}: cannot decode {channel.topic} (schema {schema.name!r}, "
                    f"encoding {schema.encoding!r})"
                )
            decoder = found
            self.decoders[schema.id] = decoder
        return _proto_dict(decoder(data))


Message = tuple[Any, Any, Any]  # (schema or None, channel, message) as mcap yields them

_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _linear_scan(f: BinaryIO, fspath: str) -> tuple[list[Message], Json]:
    """Every message and the ``vff`` metadata of a file without a usable summary or index
    (a run that was killed), read record by record up to the first incomplete one."""
    from mcap.records import Channel, Metadata, Schema
    from mcap.records import Message as McapMessage
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    out: list[Message] = []
    meta: Json = {}
    f.seek(0)
    try:
        for rec in StreamReader(f, skip_magic=False).records:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, McapMessage):
                ch = channels.get(rec.channel_id)
                if ch is not None:
                    out.append((schemas.get(ch.schema_id), ch, rec))
            elif isinstance(rec, Metadata) and rec.name == "vff" and not meta:
                meta = dict(rec.metadata)
    except Exception as e:  # mcap raises several types at a truncated or damaged record
        warnings.warn(
            f"{fspath}: the run log ends early or is damaged ({type(e).__name__}: {e}); "
            f"read the {len(out)} messages before that point",
            RuntimeWarning,
            stacklevel=3,
        )
    return out, meta


def _read_messages(f: BinaryIO, fspath: str) -> tuple[list[Message], Json]:
    """Every message (file order) and the ``vff`` metadata record of an MCAP file: through
    its summary and index when it has them, else by a linear scan."""
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.reader import make_reader

    from . import VffError

    try:
        reader = make_reader(f)
    except (InvalidMagic, McapError) as e:
        raise VffError(f"{fspath}: not an MCAP run log ({e})") from e
    try:
        meta: Json = {}
        for record in reader.iter_metadata():
            if record.name == "vff":
                meta = dict(record.metadata)
                break
        messages = list(reader.iter_messages(log_time_order=False))
    except Exception:  # no usable summary (a killed run): scan the records instead
        return _linear_scan(f, fspath)
    return messages, meta


def read_log(path: str | os.PathLike[str]) -> dict[str, pd.DataFrame]:
    """Read a run log into one DataFrame per topic (see the module docs for the columns).

    Raises an ``OSError`` with ``filename`` set when the file cannot be opened
    (``FileNotFoundError``, ``IsADirectoryError``, ``PermissionError``), ``ValueError`` for
    a path with a NUL byte (as ``open`` does) and :class:`vff.VffError` when it is not an
    MCAP file (an empty file or one shorter than the 8-byte magic included). A log cut
    short (a killed run) is read up to its last complete chunk, with a ``RuntimeWarning``.
    """
    from . import VffError

    fspath = os.fspath(path)
    rows: dict[str, list[Json]] = {}
    schemas: dict[str, str] = {}
    with open(fspath, "rb") as f:
        # The magic first: a short file (struct.error inside mcap) or an endless one such
        # as /dev/zero is refused after 8 bytes.
        head = f.read(len(_MCAP_MAGIC))
        if head != _MCAP_MAGIC:
            raise VffError(
                f"{fspath}: not an MCAP run log ({len(head)} bytes that are not the 8-byte "
                "MCAP magic)"
            )
        f.seek(0)
        messages, meta = _read_messages(f, fspath)
        proto = _Protobuf(fspath)
        for schema, channel, message in messages:
            topic = str(channel.topic)
            if topic not in schemas:
                schemas[topic] = str(schema.name) if schema is not None else ""
            log_time = message.log_time * 1e-9
            if channel.message_encoding == "protobuf":
                try:
                    msg: Any = proto.decode(schema, channel, bytes(message.data))
                except VffError:
                    raise
                except Exception as e:  # protobuf's DecodeError and kin
                    raise VffError(
                        f"{fspath}: a {topic} message at {log_time:.9f} s is not a valid "
                        f"{schema.name if schema is not None else 'protobuf'} message ({e})"
                    ) from e
            elif channel.message_encoding == "json":
                # A log from before the protobuf recorder.
                try:
                    msg = json.loads(message.data)
                except ValueError as e:
                    raise VffError(
                        f"{fspath}: a {topic} message at {log_time:.9f} s is not valid JSON ({e})"
                    ) from e
            else:
                rows.setdefault(topic, []).append(
                    {"log_time": log_time, "t": log_time, "message": bytes(message.data)}
                )
                continue
            decode = _DECODERS.get(topic, _one(_raw_row))
            t = _stamp(msg, log_time) if isinstance(msg, dict) else log_time
            bodies = decode(msg, t, meta) if isinstance(msg, dict) else [{"t": t, "message": msg}]
            rows.setdefault(topic, []).extend({"log_time": log_time, **b} for b in bodies)
    out: dict[str, pd.DataFrame] = {}
    for topic, items in rows.items():
        df = pd.DataFrame(items) if items else pd.DataFrame(columns=["log_time", "t"])
        df = df.sort_values("log_time", kind="stable").reset_index(drop=True)
        df.attrs["schema"] = schemas.get(topic, "")
        df.attrs["metadata"] = dict(meta)
        out[topic] = df
    return out
