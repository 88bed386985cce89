"""The ShellTire FMI 2.0 co-simulation FMU (DESIGN.md, "The FMU, seen from outside").

``python -m fmu build`` writes ``dist/ShellTire.fmu``; the slave is
:class:`fmu.shelltire_slave.ShellTire`, a pythonfmu ``Fmi2Slave`` over
:class:`tire_core.force_element.TireForceElement`.
"""
