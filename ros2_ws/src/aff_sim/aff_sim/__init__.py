"""The simulated world: the leader, the follower plants (point mass, helicopter), their nodes."""
