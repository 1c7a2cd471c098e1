"""Domain exceptions shared by every stage.

Each message says what was wrong and what to do about it; the CLI prints the message and exits
non-zero instead of showing a traceback.
"""


class SwarmPaintError(Exception):
    """Base of every error SwarmPaint raises on purpose."""


class ConfigError(SwarmPaintError, ValueError):
    """A configuration value is missing, of the wrong type or out of its allowed range."""


class InputDataError(SwarmPaintError, ValueError):
    """Input data (a path, a recording, a CSV, landmarks) is malformed."""


class OutputError(SwarmPaintError):
    """An output file or folder cannot be written (full disk, no permission, a file in the way)."""


class ModelError(SwarmPaintError):
    """A model file (hand landmarker, gesture classifier) is missing or unreadable."""


class DeviceError(SwarmPaintError):
    """A camera, radio or other device could not be opened or was lost."""


class FlightError(SwarmPaintError):
    """A fleet command cannot be carried out in the fleet's current state."""
