"""The shared readers of text values (mavshared/address.py, mavshared/expr.py), on both sides."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from mavshared.address import AddressError, format_hostport, parse_hostport
from mavshared.expr import ExpressionError, evaluate


@pytest.mark.parametrize(("text", "address"), [
    ("127.0.0.1:4560", ("127.0.0.1", 4560)), (":14550", ("127.0.0.1", 14550)),
    ("4560", ("127.0.0.1", 4560)), ("[::1]:5", ("::1", 5)), ("0.0.0.0:0", ("0.0.0.0", 0)),
])
def test_hostport_forms(text, address):
    assert parse_hostport(text) == address
    assert parse_hostport(format_hostport(*address)) == address


@pytest.mark.parametrize("text", ["nohost", "h:", "h:65536", "h:-1", "h:+5", "h: 5", "h:4_560",
                                  "h:²"])
def test_hostport_rejects(text):
    with pytest.raises(AddressError, match="expected HOST:PORT with an integer port 0..65535"):
        parse_hostport(text)


def test_both_processes_read_addresses_alike():
    """The sim's --bind and the FC's --sim take the same forms (``:PORT`` = 127.0.0.1)."""
    from fomav.errors import UserError
    from fomav.link.address import parse_address
    from sim.cli import build_parser

    assert build_parser().parse_args(["--bind", ":0"]).bind == parse_address(":0", "--sim")
    with pytest.raises(UserError, match="--sim 'h:x': expected HOST:PORT"):
        parse_address("h:x", "--sim")
    r = subprocess.run([sys.executable, "-m", "sim", "--bind", "h:x"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 2 and "argument --bind: expected HOST:PORT" in r.stderr


def test_expressions_one_rule():
    assert evaluate("inf") == math.inf and evaluate("-inf") == -math.inf
    assert evaluate("5/7*pi") == pytest.approx(5 / 7 * math.pi)
    assert evaluate("1" * 200) > 0
    for bad, why in (("inf - inf", "not a real number"), ("(-1)**0.5", "not a real number"),
                     ("1" * 201, "longer than 200"), ("e", "only numbers, pi, inf"),
                     ("1\0", "cannot parse")):
        with pytest.raises(ExpressionError, match=why):
            evaluate(bad)


def test_inf_in_a_scenario_is_a_value_and_finite_keys_say_so(tmp_path):
    """``end: inf`` opens a sim window; ``duration: inf`` is refused by name, on either side."""
    from fomav.errors import UserError
    from fomav.scenario.schema import load_scenario
    from sim.disturbances import parse_disturbances
    from sim.errors import SimConfigError

    ds = parse_disturbances([{"type": "step", "axis": "x", "value": 1, "end": "inf"}], "s")
    assert ds.entries[0].window.end == math.inf
    path = tmp_path / "s.yaml"
    path.write_text("name: t\nduration: inf\nreference: {type: hover, position: [0, 0, 1]}\n")
    with pytest.raises(UserError, match="key 'duration': must be finite, got inf"):
        load_scenario(path)
    with pytest.raises(SimConfigError, match=r"\[0\]\.start: must be a finite number"):
        parse_disturbances([{"type": "step", "axis": "x", "value": 1, "start": "inf"}], "s")
