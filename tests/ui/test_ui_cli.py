"""``--host`` and ``--token`` of ``swarmpaint run`` and ``demo``, and the URL they print.

Bad combinations stop before anything is served, with one line and exit status 2. A real
``swarmpaint demo`` process bound to every interface prints a URL a tablet can open (an address
of this machine, not ``0.0.0.0``) with a generated token; the test opens it over loopback.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from urllib.parse import parse_qs, urlsplit

import httpx
import pytest

from swarmpaint.app.cli import main
from swarmpaint.ui.access import lan_addresses


@pytest.mark.parametrize("command", ["run", "demo"])
@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--host", "0.0.0.0"], "ui.host = '0.0.0.0' needs an access token: pass --token auto"),
        (["--host", "192.0.2.9"], "needs an access token"),
        (["--token", "short"], "ui.token has 5 characters: use at least 16"),
        (["--host", "0.0.0.0", "--token", "pässwörd-pässwörd"], "ui.token may only hold"),
    ],
)
def test_bad_host_or_token_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], command: str, flags: list[str], needle: str
) -> None:
    assert main([command, *flags, "--no-browser"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert needle in lines[0]
    assert "Traceback" not in captured.err


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.slow
def test_demo_on_every_interface_prints_a_url_a_tablet_can_open() -> None:
    port = _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "swarmpaint.app.cli", "demo", "--no-browser"]
    flags = ["--host", "0.0.0.0", "--port", str(port), "--token", "auto"]
    with subprocess.Popen(
        [*command, *flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    ) as proc:
        try:
            line = proc.stdout.readline() if proc.stdout else ""
            assert line.startswith("SwarmPaint operator screen: http://"), line
            url = line.split()[3]
            parts = urlsplit(url)
            assert parts.hostname != "0.0.0.0"
            assert parts.hostname in [*lan_addresses(), "127.0.0.1"]
            assert parts.port == port
            token = parse_qs(parts.query)["token"][0]
            assert len(token) >= 24
            with httpx.Client(trust_env=False, timeout=10, follow_redirects=True) as http:
                page = http.get(f"http://127.0.0.1:{port}/?token={token}")
                assert page.status_code == 200
                assert page.url == f"http://127.0.0.1:{port}/"
                assert http.get(f"http://127.0.0.1:{port}/").status_code == 200
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
