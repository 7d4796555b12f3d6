"""plant_models package."""
