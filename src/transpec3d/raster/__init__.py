"""TMRP and simple projection of raster point clouds into dense images."""
