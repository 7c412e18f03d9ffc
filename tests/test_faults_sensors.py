"""Sensor faults (sim/faults.py): seen in the HIL_SENSOR / HIL_GPS stream of a real sim process."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sim_process import HOVER, Controller, SimProcess, controller, start_sim  # noqa: F401

from mavshared import scaling, units
from sim.errors import SimConfigError
from sim.faults import SensorFaults, parse_faults
from sim.world import load_world

HOME = units.MapProjection(47.397742, 8.545594)

SCENARIO = """
seed: 3
sensors:
  faults:
    - {type: bias, sensor: gyro, value: [0.1, -0.2, 0.3], start: 0.1, end: 0.2}
    - {type: stuck, sensor: accel, start: 0.2, end: 0.3}
    - {type: dropout, sensor: mag, start: 0.3, end: 0.4}
    - {type: baro_drift, rate: 2.0, start: 0.4, end: 0.6}
    - {type: noise, sensor: accel, sigma: 0.5, start: 0.6, end: 0.7}
    - {type: dropout, sensor: baro, start: 0.7, end: 0.8}
    - {type: gps_glitch, offset: [10.0, -5.0, 2.0], start: 0.3, end: 0.5}
    - {type: gps_loss, start: 0.6, end: 0.8}
    - {type: gps_loss, mode: silent, start: 0.9, end: 1.1}
"""


def _in(t, a, b):
    return a <= t < b


@pytest.mark.sitl
def test_faults_in_the_stream_of_a_real_sim_process(start_sim, controller, tmp_path):  # noqa: F811
    scn = tmp_path / "faults.yaml"
    scn.write_text(SCENARIO)
    # A slow climb so that stuck values differ from live ones.
    sim = start_sim("--scenario", str(scn), "--duration", "1.2", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    assert c.fly(lambda _s, _l: [HOVER * 1.02] * 4, sim=sim) == 600
    assert sim.wait() == 0
    stats = sim.stats()
    sensors = c.of_type("HIL_SENSOR")
    truth = {m.time_usec: m for m in c.of_type("HIL_STATE_QUATERNION")}
    seen = {"bias": 0, "stuck": 0, "mag": 0, "drift": 0, "noise": 0, "baro": 0}
    stuck_acc = None
    noise = []
    for m in sensors:
        t = m.time_usec / 1e6
        tr = truth[m.time_usec]
        gyro = (m.xgyro, m.ygyro, m.zgyro)
        true_gyro = (tr.rollspeed, tr.pitchspeed, tr.yawspeed)
        if _in(t, 0.1, 0.2):
            assert gyro == pytest.approx(tuple(g + b for g, b in zip(true_gyro, (0.1, -0.2, 0.3),
                                                                  strict=True)), abs=1e-5)
            seen["bias"] += 1
        elif t < 0.1 or _in(t, 0.2, 1.2):
            assert gyro == pytest.approx(true_gyro, abs=1e-5)
        acc = (m.xacc, m.yacc, m.zacc)
        if _in(t, 0.2, 0.3):
            stuck_acc = stuck_acc or acc
            assert acc == stuck_acc  # frozen, bits still set
            assert m.fields_updated & 0b111 == 0b111
            seen["stuck"] += 1
        if _in(t, 0.6, 0.7):
            noise.append(m.zacc - scaling.mG_to_mps2(tr.zacc))
            seen["noise"] += 1
        if _in(t, 0.3, 0.4):
            assert m.fields_updated & (0b111 << 6) == 0
            seen["mag"] += 1
        else:
            assert m.fields_updated & (0b111 << 6) == 0b111 << 6
        alt_true = tr.alt * 1e-3
        if _in(t, 0.4, 0.6):
            assert m.pressure_alt - alt_true == pytest.approx(2.0 * (t - 0.4), abs=2e-3)
            assert m.abs_pressure == pytest.approx(
                scaling.pa_to_hpa(units.isa_pressure(m.pressure_alt)), rel=1e-6)
            seen["drift"] += 1
        elif _in(t, 0.7, 0.8):
            assert m.fields_updated & (0b1111 << 9) == 0
            seen["baro"] += 1
        else:
            assert m.fields_updated & (0b1111 << 9) == 0b1111 << 9
            assert m.pressure_alt == pytest.approx(alt_true, abs=2e-3)
    assert all(v >= 49 for v in seen.values()), seen
    assert 0.35 < float(np.std(noise)) < 0.65  # σ 0.5 over 50 samples
    # The stuck accelerometer held the value of the frame before its window.
    before = next(m for m in sensors if m.time_usec == 198_000)
    assert stuck_acc == (before.xacc, before.yacc, before.zacc)
    gps = {m.time_usec: m for m in c.of_type("HIL_GPS")}
    assert sorted(gps) == [k * 100_000 for k in (0, 1, 2, 3, 4, 5, 6, 7, 8, 11)]  # 0.9, 1.0 silent
    for us, m in gps.items():
        t = us / 1e6
        tr = truth[us]
        north, east = HOME.project(m.lat * 1e-7, m.lon * 1e-7)
        tn, te = HOME.project(tr.lat * 1e-7, tr.lon * 1e-7)
        if _in(t, 0.3, 0.5):
            assert (north - tn, east - te) == pytest.approx((10.0, -5.0), abs=0.03)
            assert m.alt - tr.alt == pytest.approx(-2000, abs=2)
        elif _in(t, 0.6, 0.8):
            assert (m.fix_type, m.satellites_visible, m.eph, m.lat) == (0, 0, 65535, 0)
        else:
            assert m.fix_type == 3 and (north - tn, east - te) == pytest.approx((0, 0), abs=0.03)
    assert stats["sensor_faults"]["gps_dropped"] == 2


def test_fault_units_without_a_process():
    faults = parse_faults([{"type": "bias", "sensor": "baro", "value": 1.5},
                           {"type": "stuck", "sensor": "gps", "start": 1.0}], "s.yaml")
    sf = SensorFaults(faults, 0, HOME, 488.0)
    fields = (0, 0.0, 0.0, -9.8, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 955.0, 0.0, 500.0, 11.0,
              0x1FFF, 0)
    out = sf.hil_sensor(fields, 0.5)
    assert out[12] == 501.5 and out[10] == pytest.approx(
        scaling.pa_to_hpa(units.isa_pressure(501.5)))
    g0 = (900_000, 3, 473977420, 85455940, 488_000, 30, 40, 0, 0, 0, 0, 0, 10, 0, 0)
    g1 = (1_000_000, 3, 473977999, 85455999, 489_000, 30, 40, 5, 1, 2, 3, 0, 10, 0, 0)
    assert sf.hil_gps(g0, 0.9) == g0
    assert sf.hil_gps(g1, 1.0) == (1_000_000, *g0[1:])  # stuck: the old fix, the new stamp
    assert math.isfinite(out[10])


@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "bias", "sensor": "lidar", "value": 1}, "faults[0].sensor: must be one of gyro"),
    ({"type": "bias", "sensor": "gyro"}, "faults[0].value: missing"),
    ({"type": "bias", "sensor": "gps", "value": 3}, "faults[0].value: must be a list of 3"),
    ({"type": "freeze", "sensor": "gyro"}, "faults[0].type: must be one of noise, bias"),
    ({"type": "noise", "sensor": "gyro", "sigma": -1}, "faults[0].sigma: must be >= 0"),
    ({"type": "gps_loss", "mode": "off"}, "faults[0].mode: must be one of no_fix, silent"),
    ({"type": "gps_glitch", "offset": [1, 2]}, "faults[0].offset: must be a list of 3"),
    ({"type": "stuck", "sensor": "mag", "rate": 1}, "faults[0].rate: unknown key"),
    ({"type": "dropout", "sensor": "mag", "start": 2, "end": 1}, "faults[0].end: must be "),
    ("dropout", "faults[0]: expected a mapping"),
])
def test_bad_fault_entries_name_the_scenario_key(tmp_path, entry, message):
    import yaml

    scn = tmp_path / "bad.yaml"
    scn.write_text(yaml.safe_dump({"sensors": {"gyro": {"noise": 0.01}, "faults": [entry]}}))
    with pytest.raises(SimConfigError) as err:
        load_world(scn)
    text = str(err.value)
    assert text.startswith(f"{scn}: sensors.faults[0]") and message in text and "\n" not in text


def test_faults_are_not_taken_from_a_vehicle_file(tmp_path):
    from sim.vehicle import DEFAULT_VEHICLE

    veh = tmp_path / "v.yaml"
    veh.write_text(DEFAULT_VEHICLE.read_text() + "\nsensors: {faults: []}\n")
    with pytest.raises(SimConfigError, match=r"sensors\.faults: unknown key"):
        load_world(None, veh)
