"""``python -m mic_controller.case_study``: see :mod:`mic_controller.case_study.command_line`."""

import sys

from mic_controller.case_study.command_line import main

if __name__ == "__main__":
    sys.exit(main())
