"""``make test``'s runner: mypy and pytest, using both cores without disturbing the tests that
measure the machine.

With no arguments, the suite runs as two pytest sessions at once:

- in the foreground, at normal priority, the tests marked ``ros`` (real nodes as processes
  talking over DDS, lockstep and real-time runs: the ones whose outcome depends on getting
  the CPU in time), in the order pytest collects them, with their output live;
- alongside them, at the lowest CPU priority (``nice 19``), mypy and then every other test
  (the core, the case study, the analysis, the plants: pure computation). On this 2-core
  machine the ROS tests leave about one core idle on average (waiting for processes to start
  and for messages); at nice 19 the other session gets only what they leave (a CFS weight of
  15 against 1,024 where both want one core).

The background session starts no DDS participant (the ``ros`` marker says which tests do), so
the shared-memory leak checks of tests/conftest.py, which run only for ``ros`` tests, see only
the foreground's processes. The output of the background session follows the foreground's;
the last line counts both sessions ("suite: N passed, N failed").

With arguments (``make test PYTEST_ARGS='-k wall'``), mypy runs and then one pytest session
with exactly those arguments, as ``python -m pytest ARGS`` would.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BACKGROUND_NICE = 19
NO_TESTS_COLLECTED = 5  # pytest's exit status when a selection holds no test
MYPY_FAILED = 100  # the background session's exit status when mypy found errors


@dataclass
class Counts:
    """Outcomes of one pytest session, from its JUnit XML."""

    passed: int = 0
    failed: int = 0  # failures and errors
    skipped: int = 0  # skips and xfails

    @classmethod
    def from_junit(cls, path: Path) -> Counts:
        """A test counts once: failed if its call or set-up or teardown failed (a failure or
        error element), skipped if skipped or xfailed. No file: nothing ran (the session's exit
        status tells why); an unreadable one (pytest killed while writing it): one failure."""
        if not path.exists():
            return cls()
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            print(f"run_tests: {path.name} is not readable JUnit XML ({exc}): counted as a failure")
            return cls(failed=1)
        # pytest writes a test whose teardown errors after a failed call as two elements.
        tests: dict[tuple[str | None, str | None], set[str]] = {}
        for case in root.iter("testcase"):
            key = (case.get("classname"), case.get("name"))
            tests.setdefault(key, set()).update(child.tag for child in case)
        counts = cls()
        for outcomes in tests.values():
            if outcomes & {"failure", "error"}:
                counts.failed += 1
            elif "skipped" in outcomes:
                counts.skipped += 1
            else:
                counts.passed += 1
        return counts

    def __add__(self, other: Counts) -> Counts:
        return Counts(
            self.passed + other.passed, self.failed + other.failed, self.skipped + other.skipped
        )


def _lowest_priority() -> None:
    os.nice(BACKGROUND_NICE)


def _pytest(args: list[str], junit: Path) -> list[str]:
    return [sys.executable, "-m", "pytest", *args, f"--junitxml={junit}"]


def closing_line(counts: Counts, extra_failures: int) -> int:
    """Print the suite's last line (the plain "N passed, N failed" CI reads); the exit status."""
    failures = counts.failed + extra_failures
    print(f"suite: {counts.passed} passed, {failures} failed")
    return 1 if failures else 0


def run_serial(pytest_args: list[str], work: Path) -> int:
    """mypy, then one pytest session with the given arguments."""
    print("== mypy", flush=True)
    mypy = subprocess.run(["mypy"], cwd=REPO, check=False)
    print("== pytest", flush=True)
    junit = work / "tests.xml"
    tests = subprocess.run(_pytest(pytest_args, junit), cwd=REPO, check=False)
    counts = Counts.from_junit(junit)
    # A failure the JUnit counts do not show (no test selected, a usage error) counts as one.
    hidden = tests.returncode != 0 and counts.failed == 0
    return closing_line(counts, int(mypy.returncode != 0) + int(hidden))


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    """End a process started in a session of its own, with everything it started."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def run_split(work: Path) -> int:
    """The ros tests in the foreground, mypy and the other tests alongside at nice 19."""
    bg_log = work / "background.log"
    junit_ros, junit_rest = work / "ros.xml", work / "rest.xml"
    script = (
        "echo '== mypy'; mypy; m=$?; echo \"mypy exit status: $m\"; "
        "echo '== pytest: the tests that start no ROS node (alongside, at nice 19)'; "
        f"{shlex.join(_pytest(['-m', 'not ros', '-q'], junit_rest))}; p=$?; "
        'echo "pytest exit status: $p"; '
        f'[ "$m" -eq 0 ] && exit "$p"; exit {MYPY_FAILED}'
    )
    start = time.monotonic()
    with bg_log.open("wb") as log:
        background = subprocess.Popen(
            ["bash", "-c", script],
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # ended as a group (mypy, pytest) if this runner stops
            preexec_fn=_lowest_priority,  # noqa: PLW1509 - nice only, before exec
        )
        try:
            print(
                "== pytest: the tests marked ros (foreground); mypy and the other tests run "
                f"alongside at nice {BACKGROUND_NICE}, their output follows",
                flush=True,
            )
            foreground = subprocess.run(_pytest(["-m", "ros"], junit_ros), cwd=REPO, check=False)
            ros_s = time.monotonic() - start
            if background.poll() is None:
                print("== waiting for the background session", flush=True)
            background.wait()
        finally:
            _stop_group(background)  # only if this runner is stopping early
            # Its output, whatever happened (also when this runner is interrupted).
            sys.stdout.write(bg_log.read_text(errors="replace"))
            sys.stdout.flush()
    total_s = time.monotonic() - start
    ros, rest = Counts.from_junit(junit_ros), Counts.from_junit(junit_rest)
    both = ros + rest
    print(
        f"== suite in {total_s:.0f} s (the ros tests {ros_s:.0f} s): "
        f"ros {ros.passed} passed, {ros.failed} failed; "
        f"the others {rest.passed} passed, {rest.failed} failed; "
        f"{both.skipped} skipped or xfailed"
    )
    mypy_failed = background.returncode == MYPY_FAILED
    if mypy_failed:
        print("mypy failed: its output is above, under '== mypy'")
    # A failure the JUnit counts do not show (a session that could not start, a usage error)
    # counts as one; a selection with no test is none (the other session ran the tests).
    extra = int(mypy_failed)
    for code, counts in ((foreground.returncode, ros), (background.returncode, rest)):
        if code not in (0, NO_TESTS_COLLECTED, MYPY_FAILED) and counts.failed == 0:
            extra += 1
    if both.passed == 0:
        extra += 1
    return closing_line(both, extra)


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="mic_tests_") as work:
        return run_serial(argv, Path(work)) if argv else run_split(Path(work))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
