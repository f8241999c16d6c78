"""ROS-free shared math (units, frames, LOS geometry, SHL NN, config) and the ROS boundary."""
