"""ROS-free shared math for the AFF SITL: units, frames, quaternions, LOS geometry, SHL neural network."""
