"""Vehicles: the backend protocol, the vectorized quadrotor simulator and the fleet API (paper III.E)."""
