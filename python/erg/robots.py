"""Robots shipped with the example-robot-data package, found through the installed
distribution (never a hard-coded path)."""

from __future__ import annotations

import importlib.metadata
from functools import lru_cache
from pathlib import Path

from ._core import Robot

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """The ``share/example-robot-data`` folder of the installed example-robot-data wheel.

    The 6.x wheel ships data only, under ``cmeel.prefix/share/example-robot-data``.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as e:
        raise FileNotFoundError("the example-robot-data package is not installed") from e
    for f in dist.files or ():
        parts = Path(f).parts
        if "example-robot-data" in parts and parts[0] == "cmeel.prefix":
            root = Path(dist.locate_file(Path(*parts[: parts.index("example-robot-data") + 1])))
            if (root / "robots").is_dir():
                return root
    raise FileNotFoundError("example-robot-data is installed but its robots folder was not found")


def panda(finger_width: float = 0.0) -> Robot:
    """The Franka Emika Panda: 7 joints, fingers locked, end-effector ``panda_hand_tcp``.

    Built from example-robot-data's ``panda_collision.urdf`` (collision primitives)
    with its SRDF for the self-collision pairs.

    Args:
        finger_width: opening of each finger (m), in [0, 0.04]; the fingers are locked.
    """
    if not 0.0 <= finger_width <= 0.04:
        raise ValueError(f"finger_width must be in [0, 0.04] m, got {finger_width}")
    root = example_robot_data_dir() / "robots" / "panda_description"
    return Robot.from_urdf(
        root / "urdf" / "panda_collision.urdf",
        locked_joints={name: finger_width for name in PANDA_FINGERS},
        ee_frame="panda_hand_tcp",
        srdf=root / "srdf" / "panda.srdf",
    )
