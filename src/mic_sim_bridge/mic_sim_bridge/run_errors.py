"""How a run of ``mic_run`` fails, and with which exit status (:mod:`mic_controller.exit_codes`)."""

from __future__ import annotations

from mic_controller import exit_codes
from mic_sim_bridge.supervisor import Child


class RunError(Exception):
    """The run failed (exit status 1); the message is for the user (one or a few lines)."""


class ChildFailedError(RunError):
    """A child exited while the run was going on."""


class ChildRefusedError(RunError):
    """A child refused its configuration (it exited with the usage status): exit status 2."""


def refused(failed: Child) -> None:
    """ChildRefusedError when ``failed`` exited with the usage status (a bad parameter or a
    scenario it cannot run): the run's configuration is at fault, not the run."""
    if failed.returncode == exit_codes.USAGE:
        raise ChildRefusedError(f"{failed.describe_exit()} (its configuration):\n{failed.tail()}")
