"""
The ROS side of aff_common: the one conversion boundary and the lockstep node base.

Everything ROS-free lives in the parent package; only this subpackage imports rclpy
and message types.
"""
