"""pneumarm: control and simulation of robot arms driven by pneumatic muscles and motors."""

from pneumarm._core import (
    AntagonisticJoint,
    JointController,
    Leso,
    Muscle,
    PmaJointPlant,
    __version__,
    leso_lyapunov,
)

__all__ = [
    "AntagonisticJoint",
    "JointController",
    "Leso",
    "Muscle",
    "PmaJointPlant",
    "__version__",
    "leso_lyapunov",
]
