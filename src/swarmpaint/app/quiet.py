"""Quiet native libraries: no TFLite, glog, absl or OpenCV lines on a normal run (``-vv`` shows them).

MediaPipe (TFLite, absl logging) and OpenCV (libjpeg, videoio) write their own diagnostics
straight to file descriptor 2 from C++, where Python's logging cannot filter them: "Created
TensorFlow Lite XNNPACK delegate", "Feedback manager requires a model with a single signature",
"All log messages before absl::InitializeLog()", "Premature end of JPEG file" and the like.
Their environment variables quiet what they honour; the rest is silenced by pointing descriptor
2 at the null device while Python's ``sys.stderr`` keeps writing to the original terminal, so
SwarmPaint's own messages, warnings and errors still show.
"""

from __future__ import annotations

import os
import sys

NATIVE_LOG_ENV: dict[str, str] = {
    "GLOG_minloglevel": "2",
    "TF_CPP_MIN_LOG_LEVEL": "3",
    "ABSL_MIN_LOG_LEVEL": "2",
    "OPENCV_LOG_LEVEL": "ERROR",
    "OPENCV_VIDEOIO_DEBUG": "0",
}
"""Environment variables that quiet the native libraries (set only where the user has not)."""


def quiet_native_logs() -> None:
    """Quiet the native libraries for the rest of this process (module docstring).

    Call before MediaPipe or OpenCV is imported. Does nothing to descriptor 2 when it cannot be
    duplicated (no terminal, an unusual platform).
    """
    for name, value in NATIVE_LOG_ENV.items():
        os.environ.setdefault(name, value)
    try:
        sys.stderr.flush()
        terminal_fd = os.dup(2)
        null_fd = os.open(os.devnull, os.O_WRONLY)
    except (OSError, ValueError, AttributeError):
        return
    os.dup2(null_fd, 2)
    os.close(null_fd)
    encoding = getattr(sys.stderr, "encoding", None) or "utf-8"
    sys.stderr = open(  # noqa: SIM115 (lives as long as the process)
        terminal_fd, "w", buffering=1, encoding=encoding, errors="backslashreplace"
    )
