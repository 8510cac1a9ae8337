"""Orchestration of the commands: calibrate, annotate, split, evaluate, simulate."""
