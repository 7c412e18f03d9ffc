"""The FC side's YAML files (vehicle, gains, parameters) fail in one line, never a traceback."""

from __future__ import annotations

import pytest

from fomav.control import load_gains
from fomav.control.airframe import load_airframe
from fomav.errors import UserError
from fomav.params.store import ParamStore

LOADERS = {
    "vehicle": load_airframe,
    "gains": load_gains,
    "parameter": lambda path: ParamStore().load_yaml(path),
}


@pytest.mark.parametrize("what", sorted(LOADERS))
def test_missing_directory_and_bad_yaml_are_one_line_errors(tmp_path, what):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [\n")
    cases = ((tmp_path / "none.yaml", f"{what} file not found"),
             (tmp_path, f"{what} path is a directory, expected a YAML file"),
             (bad, "not valid YAML ("))
    for path, fragment in cases:
        with pytest.raises(UserError) as info:
            LOADERS[what](path)
        msg = str(info.value)
        assert msg.startswith(f"{path}: ") and fragment in msg and "\n" not in msg
