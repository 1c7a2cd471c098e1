"""A Crazyflie emulator: cflib's ``udp://`` link answered packet for packet, the simulator as physics.

``CrazyflieEmulator(n, cfg)`` opens one UDP port per drone; the real cflib connects to
``udp://127.0.0.1:PORT`` as to a Crazyflie (docs/crazyflie.md, "The Crazyflie emulator").
"""

from swarmpaint.vehicles.emulator.firmware import DroneStats
from swarmpaint.vehicles.emulator.server import DEFAULT_BASE_PORT, CrazyflieEmulator, EmulatorFaults

__all__ = ["DEFAULT_BASE_PORT", "CrazyflieEmulator", "DroneStats", "EmulatorFaults"]
