"""Data-set layout, manifest, split and loader."""
