"""Every controller flies the paper's three scenarios with its stored gains, and follows.

The nine full-length flights (3 controllers x (25 + 80 + 25) s simulated) dominate the
suite's time for this part (measured: 17 s for the nine, more when the cores are busy). The
bounds are the worst measured value over the three controllers with a margin of
about 2x (3x for the tiny late errors; docs/results.md has the numbers), not the
paper's: they catch a change that makes tracking clearly worse, or a lost
vehicle. The late bound of the nominal (1 cm after 10 s, from 0.35 m at t = 0)
says the loop converges, not just survives.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import compute_metrics
from fomav.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("foritsm", "feng2014", "pid")
SETTLED_AFTER = 10.0  # s: "after the transient" for the late-error bound

# scenario: (position RMS m, max |p - p_d| after 10 s m, max attitude error after 1 s rad)
BOUNDS = {
    "paper-nominal": (0.10, 0.01, 0.07),
    "paper-increasing-amplitude": (0.45, 0.90, 0.60),
    "paper-increasing-frequency": (0.12, 0.03, 0.34),
}


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", sorted(BOUNDS))
def test_flies_and_tracks(scenario, controller):
    s = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml")
    r = run_in_process(s, controller=controller)  # each flight once: no two tests share one
    rms_bound, late_bound, att_bound = BOUNDS[scenario]
    assert r.diverged_at is None, f"vehicle lost at {r.diverged_at} s"
    for series in (r.pos, r.vel, r.euler, r.thrust, r.torque, r.motor_cmd):
        assert np.all(np.isfinite(series))
    assert r.meta["nan_motor_commands"] == 0
    m = compute_metrics(r)
    assert m.duration_flown == pytest.approx(s.duration, abs=2 * r.dt)
    late = r.t >= SETTLED_AFTER
    late_err = np.max(np.linalg.norm(r.pos[late] - r.ref_pos[late], axis=1))
    assert m.position_rms < rms_bound
    assert late_err < late_bound
    assert m.attitude_max_after_1s < att_bound
