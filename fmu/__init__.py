"""FMI side of the project (import name ``bopcrane_fmu``): the crane FMU slave
(`crane_slave.py`, a PythonFMU script, not imported here) and the build with
its model-description fix-ups (`bopcrane_fmu.build`)."""
