"""Leader trajectory, follower plant (point mass and 6-DOF helicopter), MCAP recorder and the aff-sitl orchestrator."""
