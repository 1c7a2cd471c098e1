"""SwarmPaint: fly a drone swarm with bare-hand gestures in front of an ordinary webcam.

Stages (one-way dependencies, lower never imports higher):
perception -> gestures -> session -> trajectory / swarm -> vehicles; ui and app sit on top.
"""

__version__ = "0.1.0"
