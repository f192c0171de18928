"""``python -m mic_sim_bridge.estimator_study``: see :mod:`.command_line`."""

import sys

from mic_sim_bridge.estimator_study.command_line import main

if __name__ == "__main__":
    sys.exit(main())
