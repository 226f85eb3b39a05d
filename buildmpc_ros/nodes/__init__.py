"""The ROS 2 nodes, one module per executable; each is a thin layer over ``buildmpc_ros.core``."""
