"""Parameter store: typed, bounded values under PX4-style names, MAVLink encoding, YAML.

Why a store of its own: the parameter protocol needs a stable index order and
count, typed values (PX4's ``INT32`` parameters travel byte-wise in the float
``param_value``, which MAVSDK and QGroundControl expect from a PX4 autopilot),
and a set must reach the flight code at the next control step: :meth:`set`
validates and stores, and every change is queued for :meth:`take_changes`,
which the flight controller drains once per step (and logs).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cython
import yaml

from fomav.errors import UserError
from fomav.yamlfile import read_yaml

REAL32 = 9  # MAV_PARAM_TYPE_REAL32
INT32 = 6  # MAV_PARAM_TYPE_INT32
NAME_LEN = 16  # param_id is char[16]

_F = struct.Struct("<f")
_I = struct.Struct("<i")


def int_to_wire(value: int) -> float:
    """An INT32 value as PX4 sends it: the int's four bytes reinterpreted as a float."""
    return _F.unpack(_I.pack(int(value)))[0]


def wire_to_int(value: float) -> int:
    """Inverse of :func:`int_to_wire` (the float's four bytes as an int)."""
    return _I.unpack(_F.pack(value))[0]


def f32(value: float) -> float:
    """``value`` rounded to float32, what the wire can carry and a client reads back."""
    return _F.unpack(_F.pack(value))[0]


@dataclass(slots=True)
class Param:
    """One parameter: ``target`` tells the owner what it drives (e.g. a gains key path)."""

    name: str
    value: float | int
    kind: int = REAL32
    lo: float = -math.inf
    hi: float = math.inf
    target: str = ""
    doc: str = ""
    readonly: bool = False

    def wire(self) -> float:
        """``param_value`` on the wire."""
        return int_to_wire(int(self.value)) if self.kind == INT32 else f32(float(self.value))


class ParamStore:
    """Ordered parameters; index = position in insertion order (the protocol's index)."""

    def __init__(self, params: Iterable[Param] = ()) -> None:
        self._list: list[Param] = []
        self._by_name: dict[str, int] = {}
        self._changes: list[Param] = []
        self.version = 0  # counts every change of a value (ParamWatch, FcGcs.before)
        self.listeners: list[Callable[[Param], None]] = []
        for p in params:
            self.add(p)

    def add(self, p: Param) -> None:
        """Append ``p``; names are unique and at most 16 characters (MAVLink's ``param_id``)."""
        if len(p.name) > NAME_LEN or not p.name:
            raise ValueError(f"parameter name {p.name!r}: 1..{NAME_LEN} characters")
        if p.name in self._by_name:
            raise ValueError(f"parameter {p.name!r} defined twice")
        p.value = int(p.value) if p.kind == INT32 else f32(float(p.value))
        self._by_name[p.name] = len(self._list)
        self._list.append(p)

    def __len__(self) -> int:
        return len(self._list)

    def __iter__(self):
        return iter(self._list)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def index(self, name: str) -> int:
        return self._by_name[name]

    def at(self, index: int) -> Param | None:
        return self._list[index] if 0 <= index < len(self._list) else None

    def get(self, name: str) -> Param | None:
        i = self._by_name.get(name)
        return None if i is None else self._list[i]

    def value(self, name: str) -> float | int:
        """The value of ``name`` (KeyError if unknown: a programming error)."""
        return self._list[self._by_name[name]].value

    def check(self, p: Param, value: float) -> str | None:
        """Why ``value`` cannot be stored in ``p`` (None if it can)."""
        if p.readonly and value != p.value:
            return f"{p.name} is read-only"
        if not math.isfinite(value):
            return f"{p.name}: {value!r} is not a finite number"
        if p.kind == INT32 and value != int(value):
            return f"{p.name}: {value!r} is not an integer"
        if not p.lo <= value <= p.hi:
            return f"{p.name}: {value:g} is out of range [{p.lo:g}, {p.hi:g}]"
        return None

    def set(self, name: str, value: float) -> tuple[Param | None, str | None]:
        """Validate and store; returns ``(param, error)``. A changed value is queued."""
        p = self.get(name)
        if p is None:
            return None, f"unknown parameter {name!r}"
        err = self.check(p, value)
        if err is not None:
            return p, err
        new: float | int = int(value) if p.kind == INT32 else f32(float(value))
        if new != p.value:
            p.value = new
            self.version += 1
            self._changes.append(p)
            for fn in self.listeners:
                fn(p)
        return p, None

    def set_wire(self, name: str, wire_value: float, wire_type: int) -> tuple[Param | None,
                                                                            str | None]:
        """PARAM_SET: decode ``param_value`` by the parameter's own type, then :meth:`set`.

        INT32 parameters are decoded byte-wise (PX4); a client that sends an
        INT32 as a plain float cast (``wire_type`` REAL32) is accepted too when
        the value is integral, since MAVProxy does that for some autopilots.
        """
        p = self.get(name)
        if p is None:
            return None, f"unknown parameter {name!r}"
        if p.kind == INT32 and wire_type != REAL32:
            value: float = float(wire_to_int(wire_value))
        else:
            value = wire_value
        return self.set(name, value)

    def take_changes(self) -> list[Param]:
        """Parameters changed since the last call (each once, latest value)."""
        if not self._changes:
            return []
        out, seen = [], set()
        for p in reversed(self._changes):
            if p.name not in seen:
                seen.add(p.name)
                out.append(p)
        self._changes.clear()
        return out[::-1]

    # --- YAML -------------------------------------------------------------------

    def as_dict(self) -> dict[str, float | int]:
        return {p.name: p.value for p in self._list}

    def save_yaml(self, path: str | Path) -> None:
        """Write every parameter as ``NAME: value`` (sorted like the index)."""
        text = "# fomav parameters (fomav/params); load with --params FILE\n"
        text += yaml.safe_dump(self.as_dict(), sort_keys=False, default_flow_style=False)
        Path(path).write_text(text)

    def load_yaml(self, path: str | Path, strict: bool = True) -> list[str]:
        """Set the values in a YAML mapping file; bad entries are :class:`UserError` lines.

        Returns the names set. ``strict=False`` skips unknown names (a file from
        another controller) instead of failing.
        """
        src = Path(path)
        tree = read_yaml(src, "parameter")
        if tree is None:
            return []
        if not isinstance(tree, dict):
            raise UserError(f"{src}: expected a mapping NAME: value, got {type(tree).__name__}")
        done = []
        for name, value in tree.items():
            if not isinstance(name, str) or self.get(name) is None:
                if strict:
                    raise UserError(f"{src}: unknown parameter {name!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise UserError(f"{src}: parameter {name} must be a number, got {value!r}")
            p, err = self.set(name, float(value))
            if err is not None:
                raise UserError(f"{src}: {err}")
            done.append(name)
        return done


@cython.final
@cython.cclass
class ParamWatch:
    """Parameters a step reads, read again only when a value was set since (the store's
    :attr:`~ParamStore.version` moved): a lookup by name every step costs more than the
    check it feeds."""

    _names: tuple
    _kind: object
    _seen: cython.longlong  # the store's version at the last read (-1: none yet)
    _values: tuple

    def __init__(self, *names: str, kind: Callable[[float], float] = float) -> None:
        self._names, self._kind = names, kind
        self._seen = -1
        self._values = ()

    @cython.ccall
    def read(self, store: ParamStore) -> tuple:
        """The values of the names, in their order, each as ``kind``."""
        version: cython.longlong = store.version
        if version != self._seen:
            self._seen = version
            self._values = _read(self._names, self._kind, store)
        return self._values


def _read(names: tuple, kind: Callable[[float], float], store: ParamStore) -> tuple:
    """``kind`` of each named value (a function of its own: a generator in ``read`` would
    make every call build its closure)."""
    return tuple(kind(store.value(n)) for n in names)
