"""The ROS-free domain core: physics, solar, estimation, models, MPC and metrics."""
