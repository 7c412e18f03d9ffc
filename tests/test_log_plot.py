"""``fomav log plot`` on a real flight that lands and disarms, and the figure helpers.

A short mission (take off to 0.6 m, land, auto-disarm) flies through the real SITL
pair with its MCAP log; ``fomav log plot LOG`` then runs as a user types it, with
no ``--out``. The tracking errors it draws stop where the controller stopped (as
the scorer's do) instead of holding the last error to the end of the log.
"""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from support import ROOT, VEHICLE

from fomav.log import topics as T
from fomav.log.plot import PLOT_TOPICS, controller_active, default_out_dir, tracking_errors
from fomav.log.reader import open_log
from fomav.plotting import DPI, envelope, equal_axes_3d, new_figure, png_rgb, thin_path

HOP = f"""\
name: hop
duration: 12
vehicle: {VEHICLE}
initial_state: {{position: [0, 0, 0]}}
mission:
  - {{type: takeoff, altitude: 0.6}}
  - {{type: land, position: [0, 0]}}
"""


def fomav(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)


@pytest.fixture(scope="module")
def hop_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("hop")
    (tmp / "hop.yaml").write_text(HOP)
    p = fomav("scenario", "run", str(tmp / "hop.yaml"), "--no-plots", "--no-progress",
              "--out", str(tmp / "run"))
    assert p.returncode == 0, p.stderr
    return tmp / "run" / "flight.mcap"


def _series(path: Path) -> dict[str, tuple[np.ndarray, list]]:
    data: dict[str, tuple[list, list]] = {t: ([], []) for t in (*PLOT_TOPICS, T.EVENTS)}
    for topic, t_ns, obj in open_log(path).decoded((*PLOT_TOPICS, T.EVENTS)):
        data[topic][0].append(t_ns / 1e9)
        data[topic][1].append(obj)
    return {k: (np.asarray(t), o) for k, (t, o) in data.items()}


def test_plot_without_out_writes_beside_the_log_and_says_where(hop_log: Path) -> None:
    p = fomav("log", "plot", str(hop_log))
    assert p.returncode == 0, p.stderr
    out = hop_log.parent / "flight-plots"
    assert default_out_dir(hop_log) == out
    assert f"fomav log plot: 5 figures in {out}" in p.stderr
    names = {f.name for f in out.glob("*.png")}
    assert names == {"position.png", "attitude.png", "errors.png", "path3d.png",
                     "controls.png"}
    assert all((out / n).stat().st_size > 10_000 for n in names)
    assert p.stdout.split() == [str(out / n) for n in ("position.png", "attitude.png",
                                                       "errors.png", "path3d.png",
                                                       "controls.png")]
    # the command's matplotlib is lean (fomav.plotting.lean_matplotlib); with the usual
    # one, in a fresh process: the same bytes
    usual = hop_log.parent / "usual"
    code = ("import sys, matplotlib.lines\n"
            "from fomav.log.plot import plot\n"
            "assert 'Properties:' in matplotlib.lines.Line2D.set.__doc__\n"
            "plot(sys.argv[1], sys.argv[2])\n")
    subprocess.run([sys.executable, "-c", code, str(hop_log), str(usual)], cwd=ROOT,
                   check=True, timeout=120)
    assert sorted(f.name for f in usual.glob("*.png")) == sorted(names)
    for name in names:
        assert (usual / name).read_bytes() == (out / name).read_bytes(), name


def test_tracking_errors_stop_with_the_controller(hop_log: Path) -> None:
    s = _series(hop_log)
    events = dict(zip((o["message"] for o in s[T.EVENTS][1]), s[T.EVENTS][0], strict=True))
    assert "armed" in events and "disarmed" in events  # the flight landed and disarmed
    truth, ctrl = s[T.TRUTH], s[T.CONTROL]
    pos, att = tracking_errors(truth, s[T.REFERENCE], ctrl)
    t = truth[0]
    on = (t >= ctrl[0][0]) & (t <= ctrl[0][-1])
    off = (t < ctrl[0][0] - 0.01) | (t > ctrl[0][-1] + 0.01)  # 10 ms: 5 control periods
    assert ctrl[0][-1] < events["disarmed"] < t[-1] - 1.0  # a second or more of log after it
    assert np.isfinite(att[on]).all() and np.isfinite(pos[on]).all()
    assert np.isnan(att[off]).all() and np.isnan(pos[off]).all()
    assert np.isnan(att[t > events["disarmed"]]).all()  # not the last error held to the end
    assert np.isnan(att[t < events["armed"]]).all()  # nor the first one back to t = 0


def test_controller_active_is_false_across_a_gap() -> None:
    control_t = np.concatenate([np.arange(0, 1, 0.002), np.arange(2, 3, 0.002)])
    t = np.array([0.5, 0.999, 1.0005, 1.5, 1.998, 2.5, 3.5])  # last record 0.998
    assert controller_active(t, control_t).tolist() == [True, True, True, False, True, True,
                                                        False]


def test_path3d_axes_have_equal_scales() -> None:
    # a vertical climb with centimetre drift: without equal scales it is a zig-zag
    z = np.linspace(0, 1.5, 2000)
    p = np.column_stack([0.02 * np.sin(9 * z), 0.01 * np.cos(7 * z), z])
    fig = new_figure(7, 6)
    ax = fig.add_subplot(projection="3d")
    ax.plot(*p.T)
    equal_axes_3d(ax)
    fig.savefig(io.BytesIO(), format="png")
    spans = [np.ptp(lim) for lim in (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())]
    scale = np.array(spans) / np.asarray(ax.get_box_aspect())  # metres per unit of box edge
    assert scale == pytest.approx([scale[2]] * 3, rel=0.02)


def test_envelope_keeps_every_extreme_and_gap() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(12_500) * 0.002
    y = np.cumsum(rng.normal(size=t.size))
    y[6000:6100] = np.nan
    td, yd = envelope(t, y, 700)
    assert len(td) <= 4 * 700 + 20 and np.all(np.diff(td) >= 0)
    k = -(-len(y) // 700)
    for a in range(0, len(y) - k, k):  # each pixel column spans its samples' min..max
        seg = y[a:a + k]
        inside = yd[(td >= t[a]) & (td <= t[a + k - 1])]
        if np.isfinite(seg).any():
            assert np.nanmin(inside) == np.nanmin(seg) and np.nanmax(inside) == np.nanmax(seg)
    assert np.isnan(yd[(td > t[6010]) & (td < t[6090])]).all()


def test_thin_path_stays_within_its_tolerance() -> None:
    s = np.linspace(0, 4 * np.pi, 12_500)
    p = np.column_stack([np.cos(s), np.sin(s), 0.05 * s])
    keep = thin_path(p, tol=1e-3)
    assert len(keep) < len(p) / 10 and keep[0] == 0 and keep[-1] == len(p) - 1
    # every dropped point lies within tol of the polyline through the kept ones
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        seg = p[a:b + 1]
        v = p[b] - p[a]
        w = seg - p[a]
        u = np.clip(w @ v / (v @ v), 0, 1)
        assert np.linalg.norm(w - u[:, None] * v, axis=1).max() <= 1e-3 + 1e-12


def test_png_rgb_reads_back_as_the_same_pixels() -> None:
    from PIL import Image

    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    rgb[:10] = 255  # a white band, as a figure's margins
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])  # as the Agg canvas
    for pixels in (rgb, rgba):
        with Image.open(io.BytesIO(png_rgb(pixels))) as im:
            assert im.mode == "RGB" and im.size == (53, 37)
            assert np.array_equal(np.asarray(im), rgb)
            assert im.info["dpi"] == pytest.approx((DPI, DPI), abs=0.01)
