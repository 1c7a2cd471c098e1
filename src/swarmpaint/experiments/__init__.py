"""Experiments and benchmarks: crossing, tracing, scale and gesture figures (paper IV)."""
