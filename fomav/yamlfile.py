"""Reading a user's YAML file (vehicle, gains, parameters) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from fomav.errors import UserError

# libyaml's parser when PyYAML has it: 5-10x faster, the same documents and error marks
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: Path, what: str) -> Any:
    """The YAML document in ``path`` (None when empty).

    A missing file, a directory or invalid YAML is a :class:`UserError` naming the
    file and the ``what`` it should be (``"vehicle"``, ``"gains"``, ``"parameter"``).
    """
    try:
        return yaml.load(path.read_text(), Loader=LOADER)  # noqa: S506 - a safe loader
    except FileNotFoundError:
        raise UserError(f"{path}: {what} file not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: {what} path is a directory, expected a YAML file") from None
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
