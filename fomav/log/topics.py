"""Topic names of a fomav log: the writer, the tools and replay all use these.

Documented for users in ``docs/log.md``.
"""

from __future__ import annotations

import os
from pathlib import Path

LINKS = ("sim", "gcs", "offboard")
DIRECTIONS = ("in", "out")

REFERENCE = "/fc/reference"  # fomav.Reference
STATE = "/fc/state"  # fomav.VehicleState (estimator output)
CONTROL = "/fc/control"  # fomav.Control (+ Command.internals)
MOTORS = "/fc/motors"  # fomav.Motors
TIMING = "/fc/timing"  # fomav.LoopTiming
PARAMS = "/fc/params"  # fomav.ParamChange
TRUTH = "/sim/truth"  # fomav.Truth
DISTURBANCE = "/sim/disturbance"  # fomav.Disturbance
POSE_ESTIMATED = "/pose/estimated"  # foxglove.PoseInFrame
POSE_TRUTH = "/pose/truth"  # foxglove.PoseInFrame
TF = "/tf"  # foxglove.FrameTransform world -> base_link (estimated pose)
TF_TRUTH = "/tf/truth"  # foxglove.FrameTransform world -> base_link_truth (true pose)
GPS = "/gps"  # foxglove.LocationFix
EVENTS = "/events"  # foxglove.Log

WORLD_FRAME = "world"  # the paper's world frame: NWU, z up (Foxglove's 3D panel is z-up)
BODY_FRAME = "base_link"  # body FLU
TRUTH_BODY_FRAME = "base_link_truth"  # body FLU of the true pose (/tf/truth)

FOMAV_METADATA = "fomav"  # metadata record every fomav log starts with
LIBRARY_PREFIX = "fomav "  # MCAP header 'library' of a fomav log
SPOOL_SUFFIX = ".records"  # LOG.records: a lockstep flight's records until LOG is built


def mavlink_topic(link: str, direction: str, msgname: str) -> str:
    """Decoded messages: ``/mavlink/{link}/{in|out}/{MSGNAME}``."""
    return f"/mavlink/{link}/{direction}/{msgname}"


def raw_topic(link: str, direction: str) -> str:
    """Raw frames of one link and direction: ``/mavlink/{link}/{in|out}/raw``."""
    return f"/mavlink/{link}/{direction}/raw"


def spool_path(log: str | os.PathLike[str]) -> Path:
    """Where a lockstep flight's records wait for the log at ``log`` to be built
    (``LOG.records``; :mod:`fomav.fc.logspool`)."""
    return Path(os.fspath(log) + SPOOL_SUFFIX)
