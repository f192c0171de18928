"""What mic_run does to its children's scheduling, read from /proc while a lockstep run goes on:
mic_record as SCHED_BATCH once the commands flow (default placement), and Fast DDS's event
thread of sim_node and mic_node (dds.ev.*) as SCHED_BATCH unless --event-threads normal."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from harness import MIC_RUN_PROGRESS, Processes, children_of, executable_path

MIC_RUN = executable_path("mic_sim_bridge", "mic_run")


def thread_policies(pid: int) -> dict[str, set[int]]:
    """Thread name -> the scheduling policies of the threads of that name in process ``pid``."""
    policies: dict[str, set[int]] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            policy = os.sched_getscheduler(int(task.name))
        except OSError:  # a thread that ended meanwhile
            continue
        policies.setdefault(name, set()).add(policy)
    return policies


def policies_while_running(procs: Processes, tmp_path: Path, *extra: str) -> dict[str, Any]:
    out = tmp_path / "runs"
    run = procs.start(
        [
            MIC_RUN,
            "--scenario",
            "paper_1dof",
            "--duration",
            "10",
            "--out",
            out,
            "--no-analyze",
            *extra,
        ],
        name="mic_run",
    )
    # mic_run sets the policies at its first status after the commands flow, before it shows
    # that status's progress line.
    assert run.wait_for_match(MIC_RUN_PROGRESS, 180.0), run.output()
    time.sleep(0.3)
    children = children_of(run.popen.pid)
    found = {}
    for node in ("sim_node", "mic_node", "mic_record"):
        pid = next(p for p, cmd in children.items() if f"/{node} " in cmd or cmd.endswith(node))
        found[node] = thread_policies(pid)
    run.signal(signal.SIGINT)  # read: the rest of the run would only take time
    assert run.wait(timeout=60) == 130, run.output()
    return found


@pytest.mark.ros
@pytest.mark.parametrize("event_threads", ["batch", "normal"])
def test_mic_run_sets_the_recorder_and_the_event_threads_to_sched_batch(
    procs: Processes, tmp_path: Path, event_threads: str
) -> None:
    found = policies_while_running(procs, tmp_path, "--event-threads", event_threads)
    event_policy = os.SCHED_BATCH if event_threads == "batch" else os.SCHED_OTHER
    for node in ("sim_node", "mic_node"):
        threads = found[node]
        events = {name: p for name, p in threads.items() if name.startswith("dds.ev.")}
        assert events, f"{node} has no Fast DDS event thread: {sorted(threads)}"
        assert all(p == {event_policy} for p in events.values()), (node, events)
        others = set().union(*(p for name, p in threads.items() if not name.startswith("dds.ev.")))
        assert others == {os.SCHED_OTHER}, (node, threads)  # the node's own thread included
    recorder = set().union(*found["mic_record"].values())
    assert recorder == {os.SCHED_BATCH}, found["mic_record"]
