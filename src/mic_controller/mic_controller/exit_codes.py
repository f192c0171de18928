"""The exit statuses of every executable of the suite (ROS-free; the README's table).

Executables that run to an end (``mic_run``, ``mic_analyze``, the case study, the demo) exit
with one of these. The long-running nodes (``mic_node``, ``sim_node``, ``mic_record``) take
SIGINT and SIGTERM as their normal end and then exit :data:`OK`; on a bad parameter or
argument they exit :data:`USAGE`. :class:`UsageParser` is the command-line parser they use
for that.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

OK = 0
"""Done (a node: stopped by SIGINT or SIGTERM)."""

FAILED = 1
"""The run failed: a child died, a timeout passed, something needed is not installed."""

USAGE = 2
"""Bad usage or configuration: an argument, a parameter, a scenario file. One line on stderr
names the cause; nothing is run."""

VERDICT = 3
"""The run completed, but its verdict is not acceptable (reserved for a ``--check``)."""

INTERRUPTED = 130
"""Interrupted by SIGINT (128 + 2, what a shell reports for a process Ctrl-C ended) before its
end; what was done so far is kept (a run's recording is closed cleanly)."""


class UsageParser(argparse.ArgumentParser):
    """argparse whose usage error is one line on stderr, ``<prog>: error: <cause> (see
    --help)``, and exit status :data:`USAGE` (argparse's own prints the usage block first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE, f"{self.prog}: error: {message} (see --help)\n")
