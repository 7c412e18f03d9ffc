"""Controllers: FORITSM and the baselines, one interface (:mod:`fomav.control.base`).

``load_controller("foritsm" | "feng2014" | "pid" | "package.module:Class", airframe, dt)``
builds one; gains come from ``gains/<name>.yaml`` unless given (a mapping or a
YAML path; a user file may hold only the keys it changes, the rest keep their
defaults). Every problem with a gains file or an import path is a
:class:`fomav.errors.UserError` naming the file, the key path and what is
expected. Optimisers use ``Class.tunable()`` (``"a.b.c" -> (lo, hi)``) and
:func:`apply_overrides`. What a controller class must and may define is
:class:`fomav.control.base.ControllerBase`.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from fomav.control.airframe import Airframe
from fomav.control.base import gains_schema
from fomav.errors import UserError
from fomav.yamlfile import read_yaml

if TYPE_CHECKING:
    from fomav.control.base import Controller


class Scenario(Protocol):
    """What a run's choice reads of a :class:`fomav.scenario.schema.Scenario` (its
    ``controller``: ``name``, ``gains_file``, ``gains_overrides``). A protocol, not the
    import: the schema checks a scenario's ``params`` against the parameter table, which
    is built from the controllers here."""

    @property
    def controller(self) -> Any: ...

GAINS_DIR = Path(__file__).resolve().parent / "gains"
BUILTIN: dict[str, str] = {
    "foritsm": "fomav.control.foritsm:Foritsm",
    "feng2014": "fomav.control.feng2014:Feng2014",
    "pid": "fomav.control.pid:CascadedPid",
}

__all__ = [
    "BUILTIN", "GAINS_DIR", "apply_overrides", "build_controller", "controller_choice",
    "controller_class", "default_gains", "load_controller", "load_gains", "validate_gains",
]


def controller_class(spec: str) -> type:
    """``foritsm``/``feng2014``/``pid`` or ``package.module:Class`` -> the class."""
    target = BUILTIN.get(spec, spec)
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise UserError(
            f"controller '{spec}': expected one of {sorted(BUILTIN)} or 'package.module:Class'"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(
            f"controller '{spec}': cannot import module '{module_name}' ({exc})"
        ) from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise UserError(f"controller '{spec}': module '{module_name}' has no class '{attr}'")
    for method in ("reset", "update"):
        if not callable(getattr(cls, method, None)):
            raise UserError(f"controller '{spec}': class '{attr}' has no method '{method}()'")
    return cls


def load_gains(path: str | Path) -> dict[str, Any]:
    """Read a gains YAML file as a mapping (no schema check; see :func:`validate_gains`)."""
    source = Path(path)
    tree = read_yaml(source, "gains")
    if not isinstance(tree, dict):
        raise UserError(f"{source}: expected a mapping of gains, got {type(tree).__name__}")
    return _plain(tree)


def _plain(node: Any) -> Any:
    """Fresh dicts and lists: YAML anchors (``y: *pos``) must not alias each other."""
    if isinstance(node, dict):
        return {k: _plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_plain(v) for v in node]
    return node


def validate_gains(tree: Any, schema: Mapping[str, Any], source: str, path: str = "") -> None:
    """Check ``tree`` against ``schema`` (nested dicts; leaves ``(lo, hi)`` closed ranges)."""
    where = path or "<top>"
    if not isinstance(tree, Mapping):
        raise UserError(f"{source}: key '{where}' must be a mapping, got {tree!r}")
    for key in tree:
        if key not in schema:
            raise UserError(
                f"{source}: unknown key '{_join(path, key)}' (expected one of {sorted(schema)})"
            )
    for key, spec in schema.items():
        kp = _join(path, key)
        if key not in tree:
            raise UserError(f"{source}: missing key '{kp}'")
        value = tree[key]
        if isinstance(spec, Mapping):
            validate_gains(value, spec, source, kp)
            continue
        lo, hi = spec
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise UserError(f"{source}: key '{kp}' must be a number in [{lo}, {hi}], got {value!r}")
        if not lo <= value <= hi:
            raise UserError(f"{source}: key '{kp}' = {value!r} is out of range [{lo}, {hi}]")


def _join(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def default_gains(cls_or_name: type | str) -> dict[str, Any]:
    """The default gains of a built-in controller (``gains/<name>.yaml``), else ``{}``."""
    name = cls_or_name if isinstance(cls_or_name, str) else getattr(cls_or_name, "name", "")
    path = GAINS_DIR / f"{name}.yaml"
    return load_gains(path) if name in BUILTIN and path.exists() else {}


def apply_overrides(gains: Mapping[str, Any], overrides: Mapping[str, float]) -> dict[str, Any]:
    """Copy of ``gains`` with ``{"axes.x.kappa1": 2.0, ...}`` set; unknown paths are errors."""
    out = copy.deepcopy(dict(gains))
    for dotted, value in overrides.items():
        node: Any = out
        keys = dotted.split(".")
        for key in keys[:-1]:
            if not isinstance(node, dict) or key not in node:
                raise UserError(f"gains override: unknown key path '{dotted}'")
            node = node[key]
        if not isinstance(node, dict) or keys[-1] not in node:
            raise UserError(f"gains override: unknown key path '{dotted}'")
        node[keys[-1]] = value
    return out


def resolve_gains(
    cls: type, gains: Mapping[str, Any] | str | Path | None
) -> dict[str, Any]:
    """Defaults merged with ``gains`` (mapping or YAML path), checked against ``cls.schema()``."""
    base = default_gains(cls)
    if gains is None:
        tree, source = base, str(GAINS_DIR / f"{getattr(cls, 'name', '?')}.yaml")
    elif isinstance(gains, str | Path):
        tree, source = _merge(base, load_gains(gains)), str(gains)
    else:
        tree, source = _merge(base, gains), "<gains>"
    schema = gains_schema(cls)
    if schema is not None:
        validate_gains(tree, schema, source)
    return tree


def load_controller(
    spec: str, airframe: Airframe, dt: float,
    gains: Mapping[str, Any] | str | Path | None = None,
) -> Any:
    """Build the controller named by ``spec`` with its (validated) gains."""
    cls = controller_class(spec)
    tree = resolve_gains(cls, gains)
    try:
        return cls(airframe, tree, dt)
    except UserError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"controller '{spec}': rejected its gains ({exc!r})") from None


def controller_choice(
    scenario: Scenario | None, controller: str | None,
    gains: Mapping[str, Any] | str | Path | None,
) -> tuple[str, Any]:
    """The controller's name and gains (file, mapping or None) for a run.

    Caller choices override the scenario's ``controller``; without ``gains`` the
    scenario's gains file or inline gains apply when the scenario's controller is
    the one flown. No scenario: FORITSM. Here (not in the in-process loop) so that
    the flight controller, which must not import ``sim``, chooses the same way.
    """
    name = controller or (scenario.controller.name if scenario is not None else "foritsm")
    g: Any = gains
    if g is None and scenario is not None and name == scenario.controller.name:
        spec = scenario.controller
        g = spec.gains_file if spec.gains_file is not None else (spec.gains_overrides or None)
    return name, g


def build_controller(
    scenario: Scenario | None, airframe: Airframe, dt: float, controller: str | None = None,
    gains: Mapping[str, Any] | str | Path | None = None,
) -> Controller:
    """The controller to fly, chosen by :func:`controller_choice`, built with its gains."""
    name, g = controller_choice(scenario, controller, gains)
    return load_controller(name, airframe, dt, gains=g)
