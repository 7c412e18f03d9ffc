"""Where the data folders (``scenarios/``, ``tuning/``) are, for both sides.

In a source tree (a clone, an editable install: ``make``) they sit beside the
packages. An install from a wheel (``pip install .``) has no source tree: the
wheel carries a copy under ``<prefix>/share/fomav/`` (pyproject.toml,
``data-files``), found here.
"""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

from mavshared.compiled import TREE


def data_dir(name: str) -> Path:
    """``scenarios`` or ``tuning``: the source tree's folder, else an install's copy (the
    tree's path when neither exists, so that a missing file is named where expected)."""
    tree = TREE / name
    if tree.is_dir():
        return tree
    for scheme in (sysconfig.get_default_scheme(), f"{os.name}_user"):
        try:
            copy = Path(sysconfig.get_path("data", scheme)) / "share" / "fomav" / name
        except KeyError:
            continue
        if copy.is_dir():
            return copy
    return tree
