"""Stereo calibration, rectification and depth-to-disparity conversion."""
