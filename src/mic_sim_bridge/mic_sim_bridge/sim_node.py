"""sim_node: the PyBullet bridge node (not yet available)."""

from __future__ import annotations

import sys

from mic_controller.cli import not_yet_available


def main() -> int:
    return not_yet_available("sim_node", "see the 'sim_node: the PyBullet bridge' issue")


if __name__ == "__main__":
    sys.exit(main())
