"""Operator session: turns the stream of gestures and hand poses into fleet commands (paper III.A)."""
