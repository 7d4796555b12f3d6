"""C sources of the TwoLinkRobot FMU (package data read by :mod:`plant_models.build`)."""
