"""Rigid transforms, rotations about axes, and primitive fits."""
