"""Disparity error metrics."""
