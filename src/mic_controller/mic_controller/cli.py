"""Small helpers shared by the suite's executables (no ROS imports)."""

from __future__ import annotations

import sys


def not_yet_available(executable: str, issue: str) -> int:
    """Tell the user an executable is registered but not implemented yet; return exit status 2."""
    print(
        f"{executable}: not yet available in this version of the MIC suite ({issue}).",
        file=sys.stderr,
    )
    return 2
