"""The web operator screen: camera view, gesture state, 3D flight zone, controls."""
