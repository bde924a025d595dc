"""Robot descriptions: ``RobotCfg`` (``base``), the leg servo model (``actuators``), and one module per
robot giving its config (``casbot_se.casbot_se_cfg``)."""

from envs.robots.base import MotorCfg, RobotCfg

__all__ = ["MotorCfg", "RobotCfg"]
