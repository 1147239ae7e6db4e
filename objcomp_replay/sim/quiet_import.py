"""Import pybullet without its "pybullet build time" banner.

pybullet prints the banner from C at import time; on a CLI error path it would turn the promised
one-line message into two lines. Importing it once here, with the process's C-level stdout and
stderr pointed at /dev/null and flushed before they are restored, leaves every later
``import pybullet`` silent (the module is then cached).
"""

from __future__ import annotations

import ctypes
import os
import sys


def import_pybullet_quietly() -> None:
    if "pybullet" in sys.modules:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet  # noqa: F401 - cached for the modules of this package

        ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
