"""Trajectory processing: smoothing, uniform resampling, pixels to metres, timing (paper III.C)."""
