"""Test harness: real processes on a private ROS domain, always cleaned up.

Every process a test starts goes through :class:`Processes`, which ends it (SIGINT, then
SIGKILL) when the test finishes, pass or fail; it runs them with mic_run's own supervisor
(``mic_sim_bridge.supervisor``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from ament_index_python.packages import get_package_prefix

from mic_sim_bridge.supervisor import Child, Supervisor, private_domain

REPO = Path(__file__).resolve().parent.parent
HELPERS = Path(__file__).resolve().parent / "helpers"
SHM = Path("/dev/shm")
STOP_GRACE_S = 20.0  # [s] Processes.stop_all: from SIGINT to SIGKILL


@contextlib.contextmanager
def private_domain_id(first: int = 20, last: int = 100) -> Iterator[int]:
    """Reserve a ROS_DOMAIN_ID no other test session on this machine holds (mic_run's lock)."""
    with private_domain(first, last, Path("/tmp/mic_suite_domains")) as domain:
        yield domain


def fastdds_shm_files() -> set[str]:
    """Names of the Fast DDS shared-memory segments and their semaphores in /dev/shm."""
    if not SHM.is_dir():
        return set()
    return {p.name for p in SHM.iterdir() if "fastrtps" in p.name or "fast_datasharing" in p.name}


def executable_path(package: str, executable: str) -> Path:
    """What ``ros2 run <package> <executable>`` runs: ``<prefix>/lib/<package>/<executable>``."""
    return Path(get_package_prefix(package)) / "lib" / package / executable


# A started process, its output captured to files (the supervisor's Child: name, popen,
# returncode, wait, stdout, stderr, output, signal, wait_for_output, wait_for_match).
Proc = Child

# mic_run's first progress line past 0 % (it shows the first /sim/status it received, which can
# come a tenth of the run or more in: discovery).
MIC_RUN_PROGRESS = r"^ +[1-9]\d* % "


class Processes:
    """Starts processes for one test and ends every one of them afterwards (through mic_run's
    supervisor: each in a process group of its own, its stdout and stderr to files)."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.supervisor = Supervisor()
        self.killed: list[str] = []  # the names of those SIGKILLed by stop_all, in order

    @property
    def procs(self) -> list[Proc]:
        return self.supervisor.children

    def start(
        self,
        cmd: Sequence[str | os.PathLike[str]],
        name: str | None = None,
        env: dict[str, str] | None = None,
    ) -> Proc:
        """Start ``cmd`` (its environment: ours with ``env`` over it)."""
        name = name or Path(str(cmd[0])).name
        stem = f"{len(self.procs)}-{name}"
        out, err = self.workdir / f"{stem}.out", self.workdir / f"{stem}.err"
        return self.supervisor.start(name, cmd, stdout=out, stderr=err, env=env)

    def python(self, script: Path, *args: str, name: str | None = None) -> Proc:
        return self.start([sys.executable, str(script), *args], name=name or script.stem)

    def stop_all(self, grace: float = STOP_GRACE_S) -> None:
        """SIGINT to every process still running; SIGKILL to those not gone ``grace`` s later,
        whose names go to ``killed``: a node that does not exit on SIGINT is a bug of its own,
        and it leaves its Fast DDS segments behind."""
        self.supervisor.stop(
            together=True, escalation=((signal.SIGINT, grace), (signal.SIGKILL, 5.0))
        )
        self.killed = [p.name for p in self.procs if p.stopped_by is signal.SIGKILL]


class TopicProbe:
    """A node in the test process that records messages of some topics (reliable, depth 100)."""

    def __init__(self, context: object, name: str = "probe") -> None:
        import rclpy  # noqa: PLC0415 - the harness also serves tests without ROS
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415

        self.node = rclpy.create_node(name, context=context)  # type: ignore[arg-type]
        self.executor = SingleThreadedExecutor(context=context)  # type: ignore[arg-type]
        self.executor.add_node(self.node)
        self.qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.messages: dict[str, list[Any]] = {}

    def subscribe(
        self, topic: str, msg_type: type, raw: bool = False, qos: Any = None
    ) -> list[Any]:
        store: list[Any] = self.messages.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, store.append, qos or self.qos, raw=raw)
        return store

    def publisher(self, topic: str, msg_type: type) -> Any:
        return self.node.create_publisher(msg_type, topic, self.qos)

    def spin_until(self, condition: object, timeout: float, procs: Sequence[Proc] = ()) -> bool:
        """Spin until ``condition()`` is true (True) or ``timeout`` s pass (False).

        Fails early if one of ``procs`` exits."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():  # type: ignore[operator]
                return True
            for proc in procs:
                if proc.returncode is not None:
                    raise AssertionError(
                        f"{proc.name} exited with {proc.returncode}:\n{proc.output()[-3000:]}"
                    )
            self.executor.spin_once(timeout_sec=0.02)
        return bool(condition())  # type: ignore[operator]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def clean_dead_shared_memory() -> None:
    """``fastdds shm clean``: remove the Fast DDS segments of processes that died without
    cleaning up (a SIGKILLed node); segments a live process holds are left alone. A test that
    SIGKILLs a node calls this, or the session's leftover check would rightly fail."""
    subprocess.run(["fastdds", "shm", "clean"], check=False, capture_output=True, timeout=60)


def dead_shared_memory(since: set[str]) -> list[str]:
    """The Fast DDS files created after ``since`` was taken whose owner died without removing
    them: ``fastdds shm clean`` is run, and what it removed of them is returned (sorted)."""
    new_files = fastdds_shm_files() - since
    if not new_files:
        return []
    clean_dead_shared_memory()
    return sorted(new_files - fastdds_shm_files())


def children_of(pid: int) -> dict[int, str]:
    """The live child processes of ``pid``: pid -> command line (from /proc)."""
    found: dict[int, str] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:  # gone meanwhile
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found[int(entry.name)] = cmdline.replace(b"\0", b" ").decode(errors="replace").strip()
    return found


def rss_kib(pid: int) -> int:
    """Resident set size of a live process [KiB] (VmRSS in /proc/<pid>/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise ValueError(f"no VmRSS for process {pid}")


def log_lines(text: str, needle: str) -> list[tuple[float, str]]:
    """The ROS log lines of ``text`` that contain ``needle``, with their wall time [s] (the
    ``[LEVEL] [<seconds>] [node]: message`` format of the console logger)."""
    found = []
    for line in text.splitlines():
        if needle not in line:
            continue
        parts = line.split("] [", 2)
        try:
            stamp = float(parts[1])
        except (IndexError, ValueError):
            stamp = float("nan")
        found.append((stamp, line))
    return found
