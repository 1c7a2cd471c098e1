"""Gestures: landmark features, the eight-gesture classifier and its temporal stabilizer (paper III.B)."""
