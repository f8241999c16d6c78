"""Leader, follower plants (point mass, 6-DOF helicopter), recorder and the aff-sitl tool."""
