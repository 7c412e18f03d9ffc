"""``fomav log info | export | recover``: what a log holds, its data as CSV/JSON, a clean copy.

Every function opens the log through :func:`fomav.log.reader.open_log`, so bad
input is one :class:`~fomav.errors.UserError` line, and truncated logs are read
up to their last complete chunk.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
from mcap.records import Channel, Message, Metadata, Schema

from fomav.errors import UserError
from fomav.log.mcapio import McapWriter
from fomav.log.reader import FomavLog, open_log

GAP_FACTOR = 5.0  # an interval longer than 5 nominal periods (and 10 ms) is a gap
GAP_MIN_S = 0.010
# A topic whose median interval is under a fifth of its mean one comes in bursts (a
# parameter download, a mission upload): a rate over its span says nothing; count and span do.
BURST_FACTOR = 5.0


@dataclass
class TopicStats:
    """Counts and timing of one topic."""

    topic: str
    schema: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0
    intervals: list[int] = field(default_factory=list, repr=False)

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if span > 0 else 0.0

    @property
    def bursty(self) -> bool:
        """Messages in bursts, not at a rate (see :data:`BURST_FACTOR`)."""
        if len(self.intervals) < 2:
            return False
        mean = (self.last_ns - self.first_ns) / len(self.intervals)
        return sorted(self.intervals)[len(self.intervals) // 2] * BURST_FACTOR < mean

    def gaps(self) -> tuple[int, float]:
        """(number of gaps, longest interval in s)."""
        if not self.intervals:
            return 0, 0.0
        nominal = (self.last_ns - self.first_ns) / len(self.intervals)
        limit = max(GAP_FACTOR * nominal, GAP_MIN_S * 1e9)
        return sum(1 for d in self.intervals if d > limit), max(self.intervals) / 1e9


def info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Summary of a log: duration, topics (count, rate, gaps), metadata, completeness."""
    log = open_log(path)
    stats: dict[str, TopicStats] = {}
    n = 0
    for m in log.messages():
        st = stats.get(m.topic)
        if st is None:
            st = stats[m.topic] = TopicStats(m.topic, m.schema, first_ns=m.t_ns, last_ns=m.t_ns)
        else:
            st.intervals.append(m.t_ns - st.last_ns)
            st.last_ns = max(st.last_ns, m.t_ns)
        st.count += 1
        n += 1
    start = min((s.first_ns for s in stats.values()), default=0)
    end = max((s.last_ns for s in stats.values()), default=0)
    topics = []
    for st in sorted(stats.values(), key=lambda s: s.topic):
        n_gaps, longest = st.gaps()
        topics.append({"topic": st.topic, "schema": st.schema, "count": st.count,
                       "rate_hz": round(st.rate_hz, 3), "gaps": n_gaps,
                       "max_interval_s": round(longest, 6),
                       "span_s": round((st.last_ns - st.first_ns) / 1e9, 6),
                       "bursty": st.bursty})
    return {
        "path": str(log.path),
        "complete": log.complete,
        "stop_reason": log.stop_reason,
        "library": log.library,
        "start_s": start / 1e9,
        "end_s": end / 1e9,
        "duration_s": (end - start) / 1e9,
        "messages": n,
        "metadata": log.metadata,
        "topics": topics,
    }


def format_info(d: dict[str, Any], full: bool = False) -> str:
    """Human-readable :func:`info`: the topic table after a short metadata section.

    Dotted metadata keys (the controller's gains, ``axes.x.kappa1``: ~90 of them) are
    folded into one line per record unless ``full``; a bursty topic or one whose
    messages share one time shows ``burst`` or ``-`` for its rate (count and span say it).
    """
    state = "complete" if d["complete"] else (
        f"INCOMPLETE: {d['stop_reason']}; read up to the last complete chunk "
        "(`fomav log recover` writes a clean copy)")
    lines = [
        f"log:      {d['path']} ({state})",
        f"written:  {d['library']}",
        f"time:     {d['start_s']:.3f} s .. {d['end_s']:.3f} s "
        f"(duration {d['duration_s']:.3f} s, sim clock)",
        f"messages: {d['messages']} on {len(d['topics'])} topics",
        "metadata:",
    ]
    for name, kv in d["metadata"].items():
        lines.append(f"  {name}:")
        folded = [k for k in kv if "." in k] if not full else []
        for k, v in kv.items():
            if k in folded:
                continue
            if "\n" in v.strip():  # file texts (scenario, vehicle, gains YAML)
                first = v.strip().split("\n", 1)[0]
                v = f"({v.strip().count(chr(10)) + 1} lines) {first[:70]}..."
            v = v if len(v) <= 100 else v[:97] + "..."
            lines.append(f"    {k}: {v}")
        if folded:
            groups = ", ".join(dict.fromkeys(k.split(".", 1)[0] + ".*" for k in folded))
            lines.append(f"    ... {len(folded)} more values ({groups}; --full shows them)")
    width = max((len(t["topic"]) for t in d["topics"]), default=5)
    lines.append("topics:")
    lines.append(f"  {'topic':{width}s}  {'count':>8s}  {'rate Hz':>9s}  {'span s':>8s}  "
                 f"{'gaps':>5s}  {'max dt s':>9s}  schema")
    for t in d["topics"]:
        lines.append(f"  {t['topic']:{width}s}  {t['count']:8d}  {_rate(t):>9s}  "
                     f"{t['span_s']:8.3f}  {t['gaps']:5d}  {t['max_interval_s']:9.4f}  "
                     f"{t['schema']}")
    return "\n".join(lines)


def _rate(t: dict[str, Any]) -> str:
    """The rate column: Hz, ``burst`` (count and span tell), ``-`` (one time only)."""
    if t["span_s"] <= 0:
        return "-"
    return "burst" if t["bursty"] else f"{t['rate_hz']:.2f}"


# --- export --------------------------------------------------------------------------------

def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts to ``a.b`` keys and lists to ``a[0]`` keys, for CSV columns."""
    if not isinstance(obj, (dict, list)):
        return {prefix or "value": obj}
    out: dict[str, Any] = {}
    _flatten_into(out, obj, prefix)
    return out


def _flatten_into(out: dict[str, Any], obj: dict | list, prefix: str) -> None:
    """Each leaf of ``obj`` into ``out`` (one dict for the whole record, not one a leaf)."""
    is_dict = isinstance(obj, dict)
    for k, v in (obj.items() if is_dict else enumerate(obj)):
        if is_dict:
            key = f"{prefix}.{k}" if prefix else str(k)
        else:
            key = f"{prefix}[{k}]"
        if isinstance(v, (dict, list)):  # an empty one adds no column
            _flatten_into(out, v, key)
        else:
            out[key or "value"] = v


def topic_filename(topic: str, ext: str) -> str:
    """``/fc/control`` -> ``fc_control.csv``."""
    return (topic.strip("/").replace("/", "_") or "root") + ext


def _resolve_topics(log: FomavLog, wanted: Sequence[str] | None) -> list[str]:
    present = log.topics()
    if not wanted:
        return present
    missing = [t for t in wanted if t not in present]
    if missing:
        raise UserError(f"{log.path}: no topic {missing[0]!r} in the log; topics: "
                        + ", ".join(present))
    return list(dict.fromkeys(wanted))


def export(path: str | os.PathLike[str], fmt: str, topics: Sequence[str] | None,
           out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write one file per topic (``csv``: a ``t`` column in s then flattened fields;
    ``json``: JSON Lines ``{"t_ns", "topic", "data"}``). Returns the files written."""
    if fmt not in ("csv", "json"):
        raise UserError(f"export format {fmt!r}: expected csv or json")
    log = open_log(path)
    chosen = _resolve_topics(log, topics)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[tuple[int, Any]]] = {t: [] for t in chosen}
    for topic, t_ns, obj in log.decoded(chosen):
        rows[topic].append((t_ns, obj))
    written = []
    for topic in chosen:
        if fmt == "csv":
            written.append(_write_csv(out / topic_filename(topic, ".csv"), rows[topic]))
        else:
            written.append(_write_jsonl(out / topic_filename(topic, ".jsonl"), topic,
                                        rows[topic]))
    return written


def _write_csv(path: Path, rows: list[tuple[int, Any]]) -> Path:
    flat = [(t, flatten(obj)) for t, obj in rows]
    columns: dict[str, None] = {}
    for _, d in flat:
        columns.update(dict.fromkeys(d))
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["t", *columns])
        for t, d in flat:
            w.writerow([f"{t / 1e9:.9f}", *(d.get(c, "") for c in columns)])
    return path


def _write_jsonl(path: Path, topic: str, rows: list[tuple[int, Any]]) -> Path:
    with open(path, "wb") as f:
        for t, obj in rows:
            f.write(orjson.dumps({"t_ns": t, "topic": topic, "data": obj}) + b"\n")
    return path


# --- recover -----------------------------------------------------------------------------

def check_new_output(dst: str | os.PathLike[str], *inputs: str | os.PathLike[str]) -> None:
    """``dst`` may be written by recover: not one of its ``inputs``, in a folder that exists
    (else a UserError)."""
    if Path(dst).resolve() in {Path(p).resolve() for p in inputs}:
        raise UserError(f"{dst}: recover writes a new file; give an output path other than "
                        "the input")
    out_dir = Path(dst).parent
    if not out_dir.is_dir():
        raise UserError(f"{dst}: folder {out_dir} does not exist")


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> dict[str, Any]:
    """Copy every readable record of ``src`` into a clean, indexed MCAP ``dst``."""
    check_new_output(dst, src)
    log = open_log(src)
    w = McapWriter(dst, library=log.library, background=False)
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    n = 0
    try:
        for rec in log.records():
            if isinstance(rec, Message):
                cid = channel_map.get(rec.channel_id)
                if cid is not None:
                    w.add_message(cid, rec.log_time, rec.data)
                    n += 1
            elif isinstance(rec, Schema):
                if rec.id not in schema_map:
                    schema_map[rec.id] = w.add_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in channel_map:
                    channel_map[rec.id] = w.add_channel(rec.topic, rec.message_encoding,
                                                        schema_map.get(rec.schema_id, 0))
            elif isinstance(rec, Metadata):
                w.add_metadata(rec.name, dict(rec.metadata))
    finally:
        w.close()
    return {"messages": n, "channels": len(channel_map), "input_complete": log.complete,
            "input_stop_reason": log.stop_reason}
