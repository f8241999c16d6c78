"""The simulated world: the leader, the follower plants (point mass, 6-DOF helicopter) and their nodes."""
