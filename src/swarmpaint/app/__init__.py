"""Composition root: wires the stages together and owns the command line."""
