"""The recorder keeps up with the dual_arm_box stream at 1 kHz (10 messages per tick).

A measurement more than a check: it prints the messages per second the recorder sustained and
how many it lost. It asserts that nothing was lost beyond a small allowance (a shared
2-core machine under load from other processes), never a time.
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from harness import HELPERS, Processes, executable_path
from mic_controller.analysis.mcap_reader import McapRun

# A throughput check on a shared 2-core machine: a burst of load from elsewhere can cost a
# few ticks; one re-run tells that apart from a recorder that cannot keep up.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.flaky(reruns=1)]
TICKS = 10_000  # 10 s at 1 kHz


def test_the_recorder_keeps_up_with_the_1khz_dual_arm_stream(
    procs: Processes, tmp_path: Path
) -> None:
    out = tmp_path / "rate.mcap"
    rec = procs.start([executable_path("mic_controller", "mic_record"), "-o", str(out)])
    assert rec.wait_for_output("recording", timeout=30), rec.output()
    publisher = procs.python(
        HELPERS / "publish_run_stream.py", "--ticks", str(TICKS), "--rate", "1000"
    )
    assert publisher.wait(timeout=120) == 0, publisher.output()
    published = json.loads(publisher.stdout().strip().splitlines()[-1])
    rec.signal(signal.SIGINT)
    assert rec.wait(timeout=30) == 0, rec.output()
    recorded: dict[str, int] = {}
    first: int | None = None
    last = 0
    first_tick = None
    with McapRun(out) as run:
        for batch in run.batches():
            for cb in batch.values():
                if cb.channel.topic not in published["published"]:
                    continue
                if cb.channel.topic == "/clock" and first_tick is None:
                    first_tick = int.from_bytes(cb.data[0][4:8], "little") * 1000 + (
                        int.from_bytes(cb.data[0][8:12], "little") // 1_000_000
                    )
                recorded[cb.channel.topic] = recorded.get(cb.channel.topic, 0) + len(cb.data)
                first = (
                    int(cb.log_time.min()) if first is None else min(first, int(cb.log_time.min()))
                )
                last = max(last, int(cb.log_time.max()))
    sent = sum(published["published"].values())
    got = sum(recorded.values())
    span = (last - (first or last)) * 1e-9
    lost = {
        t: n - recorded.get(t, 0)
        for t, n in published["published"].items()
        if n != recorded.get(t, 0)
    }
    print(
        f"\nrecorder: {got} of {sent} messages in {span:.2f} s of reception "
        f"({got / span:.0f} msgs/s sustained; publisher ran {published['elapsed_s']:.2f} s "
        f"for {published['ticks']} ticks = {published['ticks'] / published['elapsed_s']:.0f} ticks/s); "
        f"lost {sent - got} {lost or ''} (first /clock recorded: tick {first_tick})"
    )
    assert got >= 0.99 * sent, f"lost {sent - got} of {sent}: {lost}"
