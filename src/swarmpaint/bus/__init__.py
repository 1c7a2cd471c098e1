"""The bus: SwarmPaint's stages as processes on any number of machines, over Eclipse Zenoh.

Key expressions live under ``swarmpaint/<swarm>/`` (:mod:`.keys`), messages are versioned binary
records (:mod:`.messages`). A ``node`` process owns some drones and takes their setpoints
(:mod:`.node`); :class:`~swarmpaint.bus.backend.BusBackend` is the vehicle backend that flies all
the nodes' drones as one swarm, so the fleet, the session and the mission run unchanged over it.
"""
