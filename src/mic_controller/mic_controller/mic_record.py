"""mic_record: rosbag2-compatible MCAP recorder (not yet available)."""

from __future__ import annotations

import sys

from mic_controller.cli import not_yet_available


def main() -> int:
    return not_yet_available("mic_record", "see the 'mic_record and mic_analyze' issue")


if __name__ == "__main__":
    sys.exit(main())
