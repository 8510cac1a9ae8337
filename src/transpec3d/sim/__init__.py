"""The virtual TranSpec3D rig: analytic scenes, simulated sensors, truth."""
