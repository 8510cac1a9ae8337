"""File formats: PLY, PFM, BBF, 16-bit PNG, NPY and YAML, all written atomically."""
