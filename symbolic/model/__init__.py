"""Robot models: the one internal serial-chain form and its front ends (eq. 1).

``chain`` (:class:`SerialChain`, the one internal form), ``rnea`` (recursive Newton-Euler, CRBA,
ABA), ``robot`` (:class:`RobotModel`: M, C, G, F of eq. 1; the paper arm, planar and DH arms),
``urdf`` and ``toml_file`` (the URDF and robot-TOML front ends), ``plant_params`` (the plant's
run-time physical parameters); ``shipped/`` holds the robot files shipped with the toolkit.
"""
from symbolic.model.chain import Body, Joint, RobotModelWarning, SerialChain
from symbolic.model.robot import (DHLink, Friction, RobotModel, dh_arm, from_chain,
                                  paper_arm, paper_arm_printed, planar_arm, puma560, with_tool_payload)
from symbolic.model.toml_file import load_robot_file, shipped_robots
from symbolic.model.urdf import from_urdf

__all__ = ["Body", "Joint", "RobotModelWarning", "SerialChain",
           "DHLink", "Friction", "RobotModel", "dh_arm", "from_chain", "from_urdf", "load_robot_file", "paper_arm",
           "paper_arm_printed", "planar_arm", "puma560", "with_tool_payload", "shipped_robots"]
