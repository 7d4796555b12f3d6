"""The pythonfmu facade of the controller core (the source of ``NeuroController.fmu``).

:mod:`fmu_controller.build` bundles :mod:`.neurofmu_controller_slave` into the FMU under a
content-hashed module name; importing it from here is for tests and documentation only.
"""
