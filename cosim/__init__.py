"""Co-simulation of the ShellTire FMU with a quarter vehicle (fmpy master, scenarios).

``python -m cosim cleat`` builds the FMU and runs the default cleat scenario; see
:mod:`cosim.scenarios` for the others (drop, sine, random road).
"""
