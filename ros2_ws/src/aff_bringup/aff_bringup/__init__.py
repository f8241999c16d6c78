"""
What starts and drives a run.

The graph table, run configuration, orchestrator, demo, resim, the in-process loop and the
``aff-sitl`` command.

"""
