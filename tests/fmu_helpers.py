"""Helpers shared by the FMU tests (imported by name: pytest puts tests/ on sys.path)."""


def start(slave, reals=None, ints=None, t0=0.0):
    """setupExperiment, parameters/inputs, enter and exit Initialization Mode."""
    slave.setupExperiment(startTime=t0)
    for name, value in (reals or {}).items():
        slave.setReal([slave.vr[name]], [value])
    for name, value in (ints or {}).items():
        slave.setInteger([slave.vr[name]], [value])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
