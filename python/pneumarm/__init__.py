"""pneumarm: control and simulation of robot arms driven by pneumatic muscles and motors."""

from pneumarm._core import (
    Arm,
    AntagonisticJoint,
    JointController,
    Leso,
    Muscle,
    PmaJointPlant,
    __version__,
    dh_to_modified,
    dh_to_standard,
    leso_lyapunov,
)

__all__ = [
    "Arm",
    "AntagonisticJoint",
    "JointController",
    "Leso",
    "Muscle",
    "PmaJointPlant",
    "__version__",
    "dh_to_modified",
    "dh_to_standard",
    "leso_lyapunov",
]
