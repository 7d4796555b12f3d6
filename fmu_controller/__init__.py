"""fmu_controller package."""
