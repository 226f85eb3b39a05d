"""buildmpc_ros: model predictive control of building heating and cooling on ROS 2."""

__version__ = "0.1.0"
