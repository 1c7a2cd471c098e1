"""Perception: camera, video, image and recording sources, and MediaPipe hand landmarks (paper III.B)."""
