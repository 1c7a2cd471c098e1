"""Session recordings in MCAP, their replay, and the live Foxglove view (docs/recordings.md).

- :mod:`.messages`: the channels and their versioned JSON encodings;
- :mod:`.views`: the Foxglove scene and log built from them;
- :mod:`.writer`: :class:`~.writer.SessionWriter`, plain messages to MCAP and Foxglove live;
- :mod:`.recorder`: the run loop's listener that writes every tick;
- :mod:`.reader`: reading a file back, a cut one up to its last complete chunk;
- :mod:`.replay`: re-running a recording through the pipeline, fleet playback, conversion of
  landmark recordings.
"""
