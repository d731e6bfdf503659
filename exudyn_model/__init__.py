"""exudyn_model."""
