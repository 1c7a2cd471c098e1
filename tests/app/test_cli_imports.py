"""The command line starts quickly: asking for help, the version or the configuration loads no
heavy library (numpy, scipy, matplotlib, MediaPipe, OpenCV, the web server, scikit-learn).

Each call runs in a fresh interpreter, so what it imported is exactly what ``sys.modules`` holds
afterwards; a command module that imports a heavy library at its top (instead of inside the
function that runs the command) fails here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = (
    "numpy",
    "scipy",
    "matplotlib",
    "mediapipe",
    "cv2",
    "starlette",
    "uvicorn",
    "websockets",
    "sklearn",
    "tqdm",
)

_PROBE = """
import json, sys
from swarmpaint.app.cli import main
try:
    status = main(sys.argv[2:])
except SystemExit as exc:
    status = exc.code
heavy = set(json.loads(sys.argv[1]))
loaded = sorted({m.split(".")[0] for m in sys.modules} & heavy)
print("\\nPROBE " + json.dumps({"status": status, "loaded": loaded}))
"""


def _probe(*argv: str) -> dict[str, object]:
    """Exit status of ``swarmpaint ARGV`` and the heavy modules it imported, in a new process."""
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(HEAVY), *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    last = done.stdout.rstrip().splitlines()[-1] if done.stdout.strip() else ""
    assert last.startswith("PROBE "), done.stdout + done.stderr
    result: dict[str, object] = json.loads(last.removeprefix("PROBE "))
    return result


@pytest.mark.parametrize(
    "argv",
    [
        ("--version",),
        ("--help",),
        ("config",),
        ("config", "--markdown"),
        ("bench", "--help"),
        ("gestures", "--help"),
        ("trajectory", "process", "--help"),
    ],
    ids=" ".join,
)
def test_light_commands_import_no_heavy_library(argv: tuple[str, ...]) -> None:
    result = _probe(*argv)
    assert result["status"] in (0, None)
    assert result["loaded"] == []


def test_the_probe_sees_heavy_imports_of_a_real_command() -> None:
    """The check can fail: a benchmark's own help needs its module, which imports numpy."""
    result = _probe("bench", "scale", "--help")
    assert result["status"] == 0
    assert "numpy" in result["loaded"]  # type: ignore[operator]


def test_parser_constants_name_what_the_heavy_modules_define() -> None:
    """The parser names some choices itself (to stay light); they must match the real ones."""
    from swarmpaint import config
    from swarmpaint.app.commands import fly, gestures
    from swarmpaint.app.mission import PATH_SHAPES
    from swarmpaint.gestures.classifier import WEIGHT_DTYPES, load_default
    from swarmpaint.gestures.training import Recipe
    from swarmpaint.trajectory.processing import METHODS, RECOMMENDED_METHOD

    assert tuple(shape.value for shape in PATH_SHAPES) == fly.SHAPES
    assert sorted(gestures.WEIGHT_DTYPE_NAMES) == sorted(WEIGHT_DTYPES)
    assert {k: getattr(Recipe(), k) for k in gestures.RECIPE_DEFAULTS} == gestures.RECIPE_DEFAULTS
    assert len(load_default().networks_) == gestures.SHIPPED_MEMBERS
    assert METHODS == config.SMOOTHERS
    assert config.TrajectoryConfig().method == RECOMMENDED_METHOD
