"""The two-link robot arm of Section 4 of the paper (eq. (79)) and its native FMU.

- :mod:`plant_models.parameters`: :class:`RobotParameters` (paper defaults, validation).
- :mod:`plant_models.dynamics`: the Python twin of the dynamics and the reference RK4.
- :mod:`plant_models.noise`: seeded sensor noise, bit-compatible with the FMU.
- :mod:`plant_models.variables`: the FMU's variable table (one source for C and XML).
- :mod:`plant_models.build`: :func:`build_plant_fmu` compiles ``c/`` into ``TwoLinkRobot.fmu``.
"""
