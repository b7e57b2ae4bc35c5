"""erg: the trajectory-based Explicit Reference Governor for robot arms.

Real-time constrained control: a reference ``q_r`` is filtered into an applied
reference ``q_v`` that a PD+g controller can track without ever violating torque,
joint-range, speed, obstacle and self-collision limits. The rigid-body model,
geometry and the dynamic-safety-margin rollout run in Rust (``erg._core``).
"""

from ._core import Robot, Scene, __version__
from .config import Config
from .dsm import DynamicSafetyMargin
from .governor import Governor
from .human import Human
from .robots import example_robot_data_dir, panda

__all__ = ["Config", "DynamicSafetyMargin", "Governor", "Human", "Robot", "Scene", "__version__", "example_robot_data_dir", "panda"]
