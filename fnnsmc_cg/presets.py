"""Every number of the paper in one place, with where it comes from, and every assumption.

Models (``get_model``) and controller presets (``get_controller``).  Numbers the paper does not
give are module constants marked ASSUMPTION and listed in the README's "Assumptions and
corrections" table.
"""
from __future__ import annotations

from typing import Callable

from symbolic import robot
from symbolic.controller import Controller, PIDGains, pid_controller
from symbolic.errors import ConfigError, ModelError, check_choice

__all__ = [
    "TS",
    "PID_GAINS",
    "MODEL_NAMES",
    "get_model",
    "paper_pid",
    "CONTROLLER_NAMES",
    "get_controller",
]

#: ASSUMPTION: controller sample time [s]; the paper gives none.  1 kHz is a common joint-servo
#: rate and the linearised PID loop of Section IV.A stays stable with margin there (issue 6).
TS = 1e-3

#: Section IV.A: Kp = diag[70, 50], Ki = diag[0.5, 0.3], Kd = diag[500, 350].
PID_GAINS = dict(Kp=(70.0, 50.0), Ki=(0.5, 0.3), Kd=(500.0, 350.0))

_MODELS: dict[str, Callable[[], robot.RobotModel]] = {
    "paper": lambda: robot.paper_arm(),
    "paper_payload": lambda: robot.paper_arm(payload=2.0, name="paper_arm_payload"),
    "paper_printed": lambda: robot.paper_arm_printed(),
    "planar3": lambda: robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], gravity=(0.0, -9.81), name="planar3"),
    "planar3_rod": lambda: robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], gravity=(0.0, -9.81), link="rod",
                                            name="planar3_rod"),
    "puma560": lambda: robot.puma560(),
}
MODEL_NAMES = tuple(_MODELS)


def get_model(name: str) -> robot.RobotModel:
    """Build the named model (one of ``MODEL_NAMES``)."""
    check_choice("model", name, MODEL_NAMES, ModelError)
    return _MODELS[name]()


def paper_pid(Ts: float = TS) -> Controller:
    """The PID of Section IV.A."""
    return pid_controller(PIDGains(Ts=Ts, **PID_GAINS), name="paper_pid")


_CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "pid": paper_pid,
}
CONTROLLER_NAMES = ("pid", "af", "fnnsmc", "smc", "ct")


def get_controller(name: str, Ts: float = TS) -> Controller:
    """Build the paper preset of the named controller (one of ``CONTROLLER_NAMES``)."""
    check_choice("controller", name, CONTROLLER_NAMES, ConfigError)
    if name not in _CONTROLLERS:
        raise ConfigError(f"controller: {name!r} is not built yet")
    return _CONTROLLERS[name](Ts=Ts)
