"""Child processes: started in process groups of their own with their output in log files,
watched, and stopped in order (SIGINT, then SIGTERM, then SIGKILL, each with a timeout).

mic_run runs its children (sim_node, mic_node, mic_record) through :class:`Supervisor`, and
so do the tests (``tests/harness.py``). Nothing here imports ROS: :func:`executable` looks a
package up in the ament index (a file lookup), :func:`private_domain` reserves a
ROS_DOMAIN_ID with a file lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import signal
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

# How Supervisor.stop ends a child: each signal in turn, to its process group, while it runs,
# and how long [s] to wait for its exit after that signal.
Escalation = tuple[tuple[signal.Signals, float], ...]
STOP_ESCALATION: Escalation = (
    (signal.SIGINT, 10.0),
    (signal.SIGTERM, 5.0),
    (signal.SIGKILL, 5.0),
)
DOMAIN_LOCKS = Path("/tmp/mic_run_domains")


class SupervisorError(Exception):
    """The children cannot be run or ended (not installed, no free domain, a child that
    outlived SIGKILL): one line for the user."""


def describe_exit(code: int | None) -> str:
    """``exited with status 2`` or ``was killed by SIGKILL`` (a negative Popen return code)."""
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def executable(package: str, name: str) -> Path:
    """What ``ros2 run <package> <name>`` would start; SupervisorError when it is not there."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix  # noqa: PLC0415

    try:
        path = Path(get_package_prefix(package)) / "lib" / package / name
    except PackageNotFoundError:
        raise SupervisorError(
            f"package {package} is not installed (source install/setup.bash?)"
        ) from None
    if not path.is_file():
        raise SupervisorError(f"{package}/{name} is not installed at {path}")
    return path


@contextlib.contextmanager
def private_domain(first: int, last: int, lock_dir: Path = DOMAIN_LOCKS) -> Iterator[int]:
    """A ROS_DOMAIN_ID in [first, last) that no other holder on this machine has (a file
    lock), for as long as the context lasts."""
    lock_dir.mkdir(exist_ok=True)
    for domain in range(first, last):
        handle = (lock_dir / f"{domain}.lock").open("w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            handle.close()
        return
    raise SupervisorError(f"no free ROS_DOMAIN_ID in [{first}, {last})")


@dataclass(eq=False)
class Child:
    """A started process, its output in ``stdout_path`` (and ``stderr_path``; None: its
    stderr goes to ``stdout_path`` too)."""

    name: str
    popen: subprocess.Popen[bytes]
    stdout_path: Path
    stderr_path: Path | None
    files: list[IO[bytes]] = field(default_factory=list)
    # The last signal Supervisor.stop sent it; None when it had exited before.
    stopped_by: signal.Signals | None = None

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def wait(self, timeout: float | None = None) -> int:
        return self.popen.wait(timeout=timeout)

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return "" if self.stderr_path is None else self.stderr_path.read_text(errors="replace")

    def output(self) -> str:
        return self.stdout() + self.stderr()

    def tail(self, lines: int = 15) -> str:
        """The last ``lines`` lines of its output, indented."""
        return "\n".join(f"    {line}" for line in self.output().splitlines()[-lines:])

    def describe_exit(self) -> str:
        """``mic_node was killed by SIGKILL``."""
        return f"{self.name} {describe_exit(self.popen.returncode)}"

    def signal(self, signum: int) -> None:
        """``signum`` to its process group (its own children too), if it still runs."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signum)

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """Wait until ``text`` appears in its output, or the process exits."""
        return self.wait_for_match(re.escape(text), timeout)

    def wait_for_match(self, pattern: str, timeout: float) -> bool:
        """Wait until the regular expression ``pattern`` (``^`` and ``$`` at each line) matches
        its output, or the process exits."""
        regex = re.compile(pattern, re.MULTILINE)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if regex.search(self.output()):
                return True
            if self.popen.poll() is not None:
                return regex.search(self.output()) is not None
            time.sleep(0.05)
        return False

    def close(self) -> None:
        for handle in self.files:
            handle.close()


class Supervisor:
    """Starts child processes and ends every one of them in :meth:`stop`."""

    def __init__(self) -> None:
        self.children: list[Child] = []

    def start(
        self,
        name: str,
        argv: Sequence[str | os.PathLike[str]],
        stdout: Path,
        stderr: Path | None = None,
        env: Mapping[str, str] | None = None,
        cpus: frozenset[int] | None = None,
    ) -> Child:
        """Start ``argv`` as child ``name`` in a session (process group) of its own, so that a
        Ctrl-C on the terminal reaches the supervising process only; its output to ``stdout``
        (and ``stderr``: None puts it in ``stdout`` too), its environment ours with ``env``
        over it, on the CPUs ``cpus`` (None: wherever the kernel puts it)."""
        out = stdout.open("wb")
        files: list[IO[bytes]] = [out]
        err: IO[bytes] | int = subprocess.STDOUT
        if stderr is not None:
            err = stderr.open("wb")
            files.append(err)
        popen = subprocess.Popen(
            [str(arg) for arg in argv],
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **(env or {})},
            start_new_session=True,
        )
        # Set before the child's interpreter is up (the threads it starts later inherit it);
        # a machine that refuses still runs it, unplaced.
        if cpus:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(popen.pid, cpus)
        child = Child(name, popen, stdout, stderr, files)
        self.children.append(child)
        return child

    def child(self, name: str) -> Child:
        """The (first started) child named ``name``."""
        return next(c for c in self.children if c.name == name)

    def first_dead(self) -> Child | None:
        """The first child (in start order) that is no longer running."""
        return next((c for c in self.children if not c.alive()), None)

    def set_batch(self, name: str, thread_prefix: str = "") -> None:
        """The threads of child ``name`` whose name starts with ``thread_prefix`` (all of
        them by default) to SCHED_BATCH (sched(7)): such a thread never preempts a running
        one when it wakes up (threads it starts later inherit it)."""
        for child in self.children:
            if child.name != name:
                continue
            with contextlib.suppress(OSError):
                for tid in os.listdir(f"/proc/{child.popen.pid}/task"):
                    with contextlib.suppress(OSError):
                        if thread_prefix:
                            comm = Path(f"/proc/{child.popen.pid}/task/{tid}/comm").read_text()
                            if not comm.startswith(thread_prefix):
                                continue
                        os.sched_setscheduler(int(tid), os.SCHED_BATCH, os.sched_param(0))

    def stop(
        self,
        order: Sequence[str] = (),
        together: bool = False,
        escalation: Escalation = STOP_ESCALATION,
    ) -> dict[str, int]:
        """End every child: those named in ``order`` first, in that order, then the others
        in start order; one after the other, each given the whole ``escalation``, or
        (``together``) all at once. Returns each child's exit status by name."""
        ranked = sorted(
            self.children,
            key=lambda c: order.index(c.name) if c.name in order else len(order),
        )
        for group in [ranked] if together else [[c] for c in ranked]:
            end(group, escalation)
        return {c.name: c.wait() for c in ranked}


def end(children: Sequence[Child], escalation: Escalation) -> None:
    """Send each signal of ``escalation`` to those of ``children`` still running, and wait
    for them up to its timeout, until none runs; then close their log files. SupervisorError
    names those that outlived it all."""
    for signum, timeout in escalation:
        running = [c for c in children if c.alive()]
        if not running:
            break
        for child in running:
            child.signal(signum)
            child.stopped_by = signum
        deadline = time.monotonic() + timeout
        for child in running:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
    for child in children:
        child.close()
    left = [c.name for c in children if c.alive()]
    if left:
        raise SupervisorError(f"{', '.join(left)} still running after {escalation[-1][0].name}")
