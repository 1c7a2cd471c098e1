"""Shared fixtures of the bus tests."""

from __future__ import annotations

import socket

import pytest


@pytest.fixture
def endpoint() -> str:
    """A Zenoh endpoint on a free loopback port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"
