"""The moments a scenario changes the world: disturbances, faults and vehicle events.

Every timed entry of ``disturbances``, ``sensors.faults`` and ``link_faults``
gives an event at its ``start`` and, where it has one inside the run, at its
``end`` ("... ends": the recovery after a GPS loss is scored too). Events at
the same time are one, their labels joined. They carry the metric windows
(:func:`fomav.scenario.metrics.event_metrics`: each event's window runs to the
next event or the end of the run) and the labelled vertical lines of every
figure (:func:`mark_events`). Read from the raw scenario mapping, so that a
flight log's stored scenario text gives the same events (``fomav log plot``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from fomav.scenario.schema import Scenario
from mavshared.expr import evaluate

EVENT_COLOUR = "#a02828"  # not a data colour, and not the grey of a grid line it may sit on
SAME_TIME = 1e-9  # s: events closer than this are one
_SECTIONS = (("disturbances", "disturbance"), ("faults", "sensor fault"),
             ("link_faults", "link fault"))


def scenario_events(scenario: Scenario) -> list[dict[str, Any]]:
    """``[{"t": s, "label": text}, ...]`` in time order, within ``[0, duration)``."""
    return events_from(scenario.disturbances, scenario.sensors.get("faults") or [],
                       scenario.link_faults, scenario.duration)


def events_from(disturbances: Sequence[Mapping[str, Any]], faults: Sequence[Mapping[str, Any]],
                link_faults: Sequence[Mapping[str, Any]], duration: float
                ) -> list[dict[str, Any]]:
    """The events of the three lists (already validated: numeric ``start``/``end``)."""
    raw: list[tuple[float, str]] = []
    for entries, kind in zip((disturbances, faults, link_faults), (k for _, k in _SECTIONS),
                             strict=True):
        for e in entries or []:
            raw += _entry_events(e, kind, duration)
    groups: list[tuple[float, list[str]]] = []
    for t, label in sorted(raw, key=lambda x: x[0]):
        if groups and t - groups[-1][0] <= SAME_TIME:
            groups[-1][1].append(label)
        else:
            groups.append((t, [label]))
    return [{"t": t, "label": _joined(labels)} for t, labels in groups]


def _joined(labels: list[str]) -> str:
    """One label for one time: an entry that ends where its like starts (the paper's
    stepped amplitudes) is one change, and ``sinusoids x; sinusoids y`` is ``sinusoids x, y``."""
    starts = [x for x in labels if not x.endswith(ENDS)]
    ends = [x for x in labels if x.endswith(ENDS) and x[: -len(ENDS)] not in starts]
    parts: dict[str, list[str]] = {}
    for x in dict.fromkeys(starts + ends):
        head, _, tail = x.partition(" ")
        if tail and x.removesuffix(ENDS) in _DESCRIBED:
            parts.setdefault(head, []).append(tail)
        else:
            parts.setdefault(x, [])
    return "; ".join(f"{h} {', '.join(t)}" if t else h for h, t in parts.items())


ENDS = " ends"
_DESCRIBED: set[str] = set()  # names made by _describe (type + axis): grouped by type


def _entry_events(e: Mapping[str, Any], kind: str, duration: float) -> list[tuple[float, str]]:
    name = str(e.get("label") or _describe(e, kind))
    out = []
    start = _time(e.get("start", 0.0))
    if start is not None and 0.0 <= start < duration:
        out.append((start, name))
    end = _time(e.get("end"))
    if end is not None and 0.0 < end < duration:
        out.append((end, f"{name}{ENDS}"))
    return out


def _describe(e: Mapping[str, Any], kind: str) -> str:
    what = str(e.get("type", kind))
    for key in ("axis", "sensor", "motor", "link"):
        if key in e:
            what += f" {e[key]}"
            _DESCRIBED.add(what)
            break
    return what


def _time(v: Any) -> float | None:
    """A validated time: a number, or an expression such as ``2*pi`` (schema.number)."""
    if v is None:
        return None
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    try:
        return evaluate(str(v))
    except ValueError:  # ExpressionError: not a time (validated scenarios have none)
        return None


def mark_events(axes: Iterable[Any], events: Sequence[Mapping[str, Any]]) -> None:
    """A labelled vertical line at each event on each time axis (the label on the top one)."""
    axes = list(axes)
    for i, ax in enumerate(axes):
        for ev in events:
            ax.axvline(ev["t"], color=EVENT_COLOUR, linestyle="--", linewidth=1.0, zorder=1.5)
            if i == 0:
                ax.annotate(ev["label"], xy=(ev["t"], 1.0), xycoords=("data", "axes fraction"),
                            xytext=(2, -2), textcoords="offset points", fontsize=7,
                            rotation=90, va="top", ha="left", color=EVENT_COLOUR)
