"""The rig model: calibration results, the transform chain and the rig file."""
