"""Swarm control: formations, slot assignment and potential-field collision avoidance (paper III.D)."""
