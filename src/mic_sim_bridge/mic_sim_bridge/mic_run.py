"""mic_run: runs a scenario end to end (not yet available)."""

from __future__ import annotations

import sys

from mic_controller.cli import not_yet_available


def main() -> int:
    return not_yet_available("mic_run", "see the 'mic_node and mic_run' issue")


if __name__ == "__main__":
    sys.exit(main())
