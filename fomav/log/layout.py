"""The Foxglove layout shipped as ``docs/foxglove-layout.json``, built with foxglove-sdk's types.

One layout for the flight log (MCAP) and the live view (``--foxglove``): both
have the same topics and schemas, and every panel reads the log's clock (the
live server broadcasts it). Panels: the 3D view (estimated and true pose and
frames, following ``base_link``), the tracking errors ``e_*`` and the sliding
variables ``sigma_*`` of ``/fc/control`` (the controller's internals, every
step), the thrust U1, and ``/events`` (``foxglove.Log``).

``python -m fomav.log.layout > docs/foxglove-layout.json`` rewrites the file
(``tests/test_live.py`` checks that it matches and that every topic and field it
names is in a flight log and in the live view).
"""

from __future__ import annotations

import json

from fomav.log import topics as T

CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
PLOTS = {  # title -> /fc/control fields (label = the field)
    "Tracking errors e (m, rad)": tuple(f"e_{c}" for c in CHANNELS),
    "Sliding variables \u03c3": tuple(f"sigma_{c}" for c in CHANNELS),
    "Thrust U1 (N)": ("thrust",),
}


def layout_json() -> str:
    """The layout as pretty JSON (needs foxglove-sdk)."""
    import foxglove.layouts as fl

    def plot(title: str, fields: tuple[str, ...]) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f"{T.CONTROL}.{f}", label=f, enabled=True,
                                 timestamp_method="receiveTime") for f in fields],
            show_legend=True, legend_display="floating", show_plot_values_in_legend=True,
            show_x_axis_labels=True, show_y_axis_labels=True, is_synced=True,
            x_axis_val="timestamp", following_view_width=10.0))

    three_d = fl.ThreeDeePanel(title="3D: estimate (axes), truth (arrow)", config=fl.ThreeDeeConfig(
        follow_tf=T.BODY_FRAME, fixed_frame=T.WORLD_FRAME, follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(perspective=True, distance=8.0, phi=60.0,
                                            theta_offset=45.0, fovy=45.0, near=0.01,
                                            far=500.0),
        transforms={f"frame:{f}": fl.BaseRendererLayerSettingsTransform(visible=True)
                    for f in (T.WORLD_FRAME, T.BODY_FRAME, T.TRUTH_BODY_FRAME)},
        topics={T.POSE_ESTIMATED: fl.BaseRendererPoseTopicSettings(visible=True, type="axis",
                                                                   axis_scale=0.5),
                T.POSE_TRUTH: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow",
                                                               color="#3fb950ff")},
        layers={"grid": fl.BaseRendererGridLayerSettings(
            visible=True, instance_id="grid", label="Grid", frame_id=T.WORLD_FRAME,
            size=20.0, divisions=20.0)}))
    plots = [fl.SplitItem(content=plot(title, fields)) for title, fields in PLOTS.items()]
    events = fl.LogPanel(title="Events", config=fl.LogConfig(topic_to_render=T.EVENTS,
                                                             min_log_level=1))
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=three_d),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            *plots, fl.SplitItem(proportion=0.7, content=events)])),
    ]))
    return json.dumps(json.loads(layout.to_json()), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
