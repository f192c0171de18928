"""mic_run: run one scenario end to end, recorded, and report it.

    ros2 run mic_sim_bridge mic_run --scenario paper_1dof --law mic [--duration 10] [--out runs/]

Starts ``mic_record``, ``sim_node`` and ``mic_node`` as child processes on a ROS domain of
its own, shows progress in sim time, stops them cleanly when the scenario's duration has been
simulated, and prints where the MCAP file is and the run's headline metrics (from
``mic_analyze``). A child that fails stops the others; its error is shown and mic_run exits
non-zero (1). When it is mic_node, the simulator and the recorder are given time first to
show its watchdog taking over (it holds the arms), which the recording keeps. Ctrl-C (SIGINT)
or SIGTERM stops everything cleanly and keeps the recording. A bad ``--out`` (a file where a
directory must be, no permission) is refused with one line and status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mic_controller import topics
from mic_controller.scenario import ESTIMATORS, LAWS, Scenario, ScenarioError, load_scenario

DOMAIN_RANGE = (120, 230)  # ROS_DOMAIN_IDs mic_run picks from (tests use 20-99)
SENSOR_TOPICS = (
    topics.CLOCK,
    topics.JOINT_STATES,
    topics.OBJECT_ODOM,
    topics.CONTACT_WRENCH,
    topics.SIM_STATUS,
)


class RunError(Exception):
    """The run cannot go on; the message is for the user (one or a few lines)."""

    status = 1


class UsageError(RunError):
    """A bad command line the parser cannot see (an unusable ``--out``): exit status 2."""

    status = 2


class ChildFailedError(RunError):
    """A child exited while the run was going on."""


# After mic_node died: how long the simulator's watchdog may take to report (on /sim/status)
# that it holds the arms, beyond its own command timeout, before mic_run stops it anyway.
WATCHDOG_REPORT_GRACE_S = 5.0


def describe_exit(code: int | None) -> str:
    """``exited with status 2`` or ``was killed by SIGKILL`` (a negative Popen return code)."""
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def prepare_out_dir(out: Path, name: str) -> Path:
    """``out/name``, created; UsageError (one line) when that cannot be."""
    out_dir = out / name
    in_the_way = next((p for p in (out_dir, *out_dir.parents) if p.exists()), None)
    if in_the_way is not None and not in_the_way.is_dir():
        raise UsageError(f"--out {out}: {in_the_way} is a file, not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # no permission, a read-only file system, ...
        raise UsageError(f"--out {out}: cannot create {out_dir}: {exc.strerror or exc}") from None
    mcap = out_dir / f"{name}.mcap"
    if mcap.is_dir():
        raise UsageError(f"--out {out}: {mcap} is a directory, not a recording")
    return out_dir


def executable(package: str, name: str) -> Path:
    """What ``ros2 run <package> <name>`` would start."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix  # noqa: PLC0415

    try:
        path = Path(get_package_prefix(package)) / "lib" / package / name
    except PackageNotFoundError:
        raise RunError(f"package {package} is not installed (source install/setup.bash?)") from None
    if not path.is_file():
        raise RunError(f"{package}/{name} is not installed at {path}")
    return path


@contextlib.contextmanager
def private_domain(
    first: int = DOMAIN_RANGE[0],
    last: int = DOMAIN_RANGE[1],
    lock_dir: Path = Path("/tmp/mic_run_domains"),
) -> Iterator[int]:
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
    raise RunError(f"no free ROS_DOMAIN_ID in [{first}, {last})")


@dataclass
class Child:
    name: str
    popen: subprocess.Popen[bytes]
    log: Path
    handle: IO[bytes]

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, lines: int = 15) -> str:
        text = self.log.read_text(errors="replace").splitlines()
        return "\n".join(f"    {line}" for line in text[-lines:])

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
        try:
            code = self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait(timeout=5.0)
        self.handle.close()
        return code


@dataclass
class Run:
    args: argparse.Namespace
    out_dir: Path
    env: dict[str, str]
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, cmd: list[str | Path], cpus: set[int] | None = None) -> Child:
        log = self.out_dir / f"{name}.log"
        handle = log.open("wb")
        popen = subprocess.Popen(
            [str(c) for c in cmd],
            stdout=handle,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=self.env,
            start_new_session=True,  # Ctrl-C on the terminal reaches mic_run only
        )
        # Set before the child's interpreter is up (it starts its threads later, which
        # inherit it); a machine that refuses still runs, unplaced.
        if cpus:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(popen.pid, cpus)
        child = Child(name, popen, log, handle)
        self.children.append(child)
        return child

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

    def failed_child(self) -> Child | None:
        return next((c for c in self.children if not c.alive()), None)

    def stop_all(self) -> dict[str, int]:
        codes: dict[str, int] = {}
        # Controller first (no more commands), then the simulator, the recorder last.
        for name in ("mic_node", "sim_node", "mic_record"):
            for child in self.children:
                if child.name == name:
                    codes[name] = child.stop()
        return codes


class Progress:
    """A progress bar in sim time on a terminal, plain lines (every 10 %) otherwise."""

    def __init__(self, duration: float) -> None:
        self.duration = duration
        self.tty = sys.stdout.isatty()
        self._last_decile = -1

    def show(self, sim_time: float, rtf: float | None) -> None:
        """``sim_time`` [s] reached, at ``rtf`` (sim seconds per wall second so far; None at
        the first status, which has nothing to count from)."""
        fraction = min(1.0, sim_time / self.duration) if self.duration > 0 else 1.0
        speed = f"  ({rtf:4.2f}x real time)" if rtf is not None else ""
        if self.tty:
            bar = "#" * int(30 * fraction)
            print(
                f"\r  [{bar:<30}] {sim_time:6.2f} / {self.duration:.2f} s sim{speed}",
                end="",
                flush=True,
            )
        elif (decile := int(10 * fraction + 1e-9)) > self._last_decile:  # 1.2 / 3 is 0.3999...
            self._last_decile = decile
            print(
                f"  {100 * fraction:3.0f} %  {sim_time:6.2f} / {self.duration:.2f} s sim{speed}",
                flush=True,
            )

    def done(self) -> None:
        if self.tty:
            print()


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="mic_run", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario", required=True, help="scenario name (config/scenarios) or YAML file"
    )
    parser.add_argument(
        "--law", choices=LAWS, default=None, help="control law (default: the scenario's)"
    )
    parser.add_argument(
        "--estimator", choices=ESTIMATORS, default=None, help="contact-force estimator"
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="sim time to run [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("runs"), help="directory for the run (default: runs/)"
    )
    parser.add_argument("--name", default=None, help="run name (default: <scenario>_<law>)")
    parser.add_argument(
        "--realtime", action="store_true", help="step on the wall clock instead of lockstep"
    )
    parser.add_argument(
        "--no-analyze", action="store_true", help="do not run mic_analyze at the end"
    )
    parser.add_argument(
        "--start-timeout",
        type=float,
        default=60.0,
        help="wall seconds for the processes to connect",
    )
    parser.add_argument(
        "--cpu-placement",
        choices=PLACEMENTS,
        default="auto",
        help="auto (default): controller-apart in lockstep, simulator-apart in real time. "
        "simulator-apart: sim_node gets a core of its own, mic_node and mic_record share "
        "another; controller-apart: mic_node gets a core of its own, sim_node and mic_record "
        "share another; in both mic_record runs as SCHED_BATCH once the commands flow (it never "
        "preempts the process it shares a core with when it wakes up). Measured on 2 cores, "
        "lockstep, 4 s runs interleaved: controller-apart with the bridge blocking (the "
        "recorder works while the bridge waits, mic_node has a core to itself) against "
        "simulator-apart with the bridge polling, at a middling hour of the VM dual_arm_box "
        "0.95x vs 0.87x (faster in 10 of 12 pairs), paper_1dof 0.92x vs 0.84x (5 of 6); at a "
        "fast hour the other way round, dual_arm_box 1.09x vs 1.17x (slower in 5 of 6); real "
        "time, simulator-apart: 4.4-7.6 %% vs 17.7-21.3 %% late ticks unplaced. none: the "
        "kernel places the "
        "processes; pair: sim_node and mic_node share one core, mic_record gets the others "
        "(with --sim-wait sleep; measured slower: 0.59x)",
    )
    parser.add_argument(
        "--sim-wait",
        choices=("auto", "poll", "sleep"),
        default="auto",
        help="auto (default): sleep in lockstep, poll in real time. poll: sim_node waits for "
        "commands and ticks busy (one core busy; measured on 2 cores, dual_arm_box, real time: "
        "38-49 %% -> 7-17 %% late ticks against sleep); sleep: it blocks in its executor, "
        "which in lockstep leaves its core to mic_record while mic_node computes (see "
        "--cpu-placement)",
    )
    parser.add_argument(
        "--controller-tick",
        choices=("auto", "sensors", "timer"),
        default="auto",
        help="what starts a tick of mic_node: sensors (each new sensor stamp) or timer (its "
        "1 kHz timer on /clock, using the newest samples); auto (default): sensors in "
        "lockstep, which needs it, timer in real time. Measured on 2 cores, dual_arm_box, "
        "real time, 20 s: timer 0.80-1.02 %% late ticks, 67-73 %% of them answered; sensors "
        "4.2-7.8 %% late, 76-86 %% answered (mic_node shares its core with mic_record and "
        "skips the sensor samples it is too late for; each answer taken costs the bridge too)",
    )
    parser.add_argument(
        "--event-threads",
        choices=("batch", "normal"),
        default="batch",
        help="batch (default): once the commands flow, Fast DDS's event thread (dds.ev.*) of "
        "sim_node and of mic_node runs as SCHED_BATCH. A reliable writer wakes it at every "
        "sample it sends (to restart a timer), and a woken thread of normal policy preempts "
        "the node mid-tick. Measured on 2 cores, dual_arm_box: lockstep 1.05-1.08x vs "
        "0.98-1.01x real time, sensor-to-command median 0.57-0.59 vs 0.62-0.65 ms; real "
        "time 15 s: 0.12-0.27 %% vs 0.67-0.85 %% late ticks. normal: left as started",
    )
    parser.add_argument(
        "--clock-every",
        type=int,
        default=None,
        metavar="N",
        help="the bridge publishes /clock every N ticks (default: 10 in lockstep, where the "
        "controller ticks on the sensor stamps and needs no /clock; 1 in real time, where "
        "its timer runs on /clock). Measured on 2 cores, dual_arm_box, lockstep: 10 gives "
        "0.97-1.00x real time and a 0.62-0.65 ms median sensor-to-command time where 1 "
        "gives 0.95-0.96x and 0.72-0.73 ms",
    )
    parser.add_argument(
        "--separate-topics",
        choices=("with-sensors", "after-command"),
        default="with-sensors",
        help="lockstep: when the bridge sends the separate sensor topics and /clock (which "
        "the recorder takes; mic_node reads /sim/sensors): right after /sim/sensors, while "
        "mic_node computes, or once the tick's command has come (sim_node's "
        "separate_after_command). Measured on 2 cores, 2026-12-17: after-command lowered the "
        "sensor-to-command median in all 10 interleaved pairs, and the real-time factor rose "
        "in 6 of 7 pairs on a slow VM but fell on a loaded one (0.46x against 0.49x in 3 "
        "pairs: the publishes then lie on the bridge's critical path); the recording's latency "
        "then comes from /sim/status",
    )
    args = parser.parse_args(argv)
    if args.clock_every is None:
        args.clock_every = 1 if args.realtime else LOCKSTEP_CLOCK_EVERY
    if args.clock_every < 1:
        parser.error(f"--clock-every must be >= 1, got {args.clock_every}")
    if args.controller_tick == "auto":
        args.controller_tick = "timer" if args.realtime else "sensors"
    if not args.realtime and args.controller_tick == "timer":
        parser.error("--controller-tick timer needs --realtime: lockstep steps on the answers")
    if args.realtime and args.clock_every != 1:
        parser.error("--clock-every must be 1 with --realtime: mic_node's timer runs on /clock")
    if args.sim_wait == "auto":
        args.sim_wait = "poll" if args.realtime else "sleep"
    if args.cpu_placement == "auto":
        args.cpu_placement = "simulator-apart" if args.realtime else "controller-apart"
    if args.cpu_placement == "pair" and args.sim_wait == "poll":
        parser.error(
            "--cpu-placement pair puts sim_node and mic_node on one core, where a polling "
            "bridge would take it from the controller: use it with --sim-wait sleep"
        )
    if args.duration is not None and not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    return args


# Lockstep: /clock every this many ticks (see --clock-every).
LOCKSTEP_CLOCK_EVERY = 10
# --cpu-placement's choices (see its help).
PLACEMENTS = ("auto", "controller-apart", "simulator-apart", "none", "pair")


def wait_for_recorder(node: Any, run: Run, deadline: float, scenario: Scenario) -> None:
    """Until mic_record subscribes to every sensor topic (so that no tick goes unrecorded)."""
    expected = (*SENSOR_TOPICS, *(topics.ft_wrench(a.name) for a in scenario.arms))
    while time.monotonic() < deadline:
        subscribed = [
            t
            for t in expected
            if any(
                info.node_name == "mic_record" for info in node.get_subscriptions_info_by_topic(t)
            )
        ]
        if len(subscribed) == len(expected):
            return
        failed = run.failed_child()
        if failed is not None:
            raise RunError(
                f"{failed.name} {describe_exit(failed.popen.returncode)} while starting:\n{failed.tail()}"
            )
        time.sleep(0.05)
    raise RunError("mic_record did not subscribe to the simulator's topics in time")


def child_failure(
    run: Run,
    failed: Child,
    node: Any,
    latest: dict[str, Any],
    scenario: Scenario,
    stop: dict[str, bool],
    stepping: bool,
) -> str:
    """What to tell about a child that exited mid-run. When it is mic_node and the simulator
    was ``stepping`` (before the first command it waits, and there is nothing to hold), first
    wait (a bounded time) for the simulator to report on /sim/status that its watchdog holds
    the arms: stopping the simulator at once would end the run -- and the recording -- before
    the watchdog's timeout, and the recording would not show the hold."""
    import rclpy  # noqa: PLC0415

    rate = scenario.physics.control_rate_hz
    last = latest.pop("status", None)
    at = f" at about {last.tick / rate:.2f} s of sim time" if last is not None else ""
    lines = [f"{failed.name} {describe_exit(failed.popen.returncode)}{at}:", failed.tail()]
    others = [c for c in run.children if c is not failed]
    if failed.name != "mic_node" or not stepping or not all(c.alive() for c in others):
        return "\n".join(lines)
    print(
        f"mic_run: {failed.name} {describe_exit(failed.popen.returncode)}{at}: waiting for the "
        "simulator's watchdog to hold the arms, then stopping",
        file=sys.stderr,
        flush=True,
    )
    lost = time.monotonic()
    timeout = scenario.watchdog.timeout_s(lockstep=not run.args.realtime)
    deadline = lost + timeout + WATCHDOG_REPORT_GRACE_S
    held = None
    while time.monotonic() < deadline and not stop["now"] and all(c.alive() for c in others):
        rclpy.spin_once(node, timeout_sec=0.05)
        status = latest.get("status")
        if status is not None and status.watchdog_active:
            held = status
            break
    if held is not None:
        lines.append(
            f"mic_run: the simulator's watchdog holds the arms ({held.watchdog_hold} hold; "
            f"reported at {held.tick / rate:.2f} s of sim time, {time.monotonic() - lost:.2f} s "
            "after mic_node was found gone)"
        )
    else:
        lines.append(
            "mic_run: the simulator did not report its watchdog holding the arms within "
            f"{time.monotonic() - lost:.1f} s"
        )
    return "\n".join(lines)


def closing_timing(timing_file: Path, duration: float, seen_s: float, seen_wall: float) -> str:
    """The run's wall time and real-time factor as the bridge measured them from its first step
    (its timing report), else as mic_run saw them: ``seen_s`` [s] of sim time in ``seen_wall``
    [s] between the first and the last /sim/status it received."""
    try:
        report = json.loads(timing_file.read_text())
        wall, rtf = float(report["wall_s"]), float(report["real_time_factor"])
    except (OSError, ValueError, KeyError, TypeError):
        rtf = seen_s / seen_wall if seen_wall > 0 else 0.0
        return (
            f"{duration:g} s of sim time; {seen_s:.2f} s of it in {seen_wall:.1f} s of wall time "
            f"({rtf:.2f}x real time; the bridge's timing report is missing)"
        )
    return f"{duration:g} s of sim time in {wall:.1f} s of wall time ({rtf:.2f}x real time)"


def recording_after_failure(mcap: Path, codes: dict[str, int]) -> str:
    """One line on the recording of a run that a failed child ended."""
    code = codes.get("mic_record")
    if code == 0:
        return f"mic_run: recording (closed cleanly, up to the failure): {mcap}"
    if code is None:
        return "mic_run: no recording (mic_record was not started)"
    return f"mic_run: recording (truncated: mic_record {describe_exit(code)}): {mcap}"


def execute(args: argparse.Namespace, stop: dict[str, bool]) -> int:
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        raise RunError(str(exc)) from None
    law = args.law or scenario.controller.law
    duration = args.duration or scenario.duration_s
    ticks = round(duration * scenario.physics.control_rate_hz)
    name = args.name or f"{scenario.name}_{law}" + (f"_{args.estimator}" if args.estimator else "")
    out_dir = prepare_out_dir(args.out, name)
    mcap = out_dir / f"{name}.mcap"
    if mcap.exists():
        mcap.unlink()  # a re-run replaces the previous recording of the same name
    scenario_file = str(scenario.source)

    import rclpy  # noqa: PLC0415 - only once the arguments are known good

    with private_domain() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        run = Run(args, out_dir, env)
        available = sorted(os.sched_getaffinity(0))
        sim_cpus = mic_cpus = recorder_cpus = None
        if args.cpu_placement == "pair" and len(available) >= 2 and not args.realtime:
            sim_cpus = mic_cpus = {available[0]}
            recorder_cpus = set(available[1:])
        elif args.cpu_placement == "controller-apart" and len(available) >= 2:
            sim_cpus = recorder_cpus = {available[0]}
            mic_cpus = set(available[1:])
        elif args.cpu_placement == "simulator-apart" and len(available) >= 2:
            sim_cpus = {available[0]}
            mic_cpus = recorder_cpus = set(available[1:])
        print(
            f"mic_run: {scenario.name} with {law}, {duration:g} s of sim time "
            f"({'real time' if args.realtime else 'lockstep'}), ROS_DOMAIN_ID={domain}, "
            f"CPU placement {args.cpu_placement}",
            flush=True,
        )
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        node = rclpy.create_node("mic_run")
        from mic_msgs.msg import SimStatus  # noqa: PLC0415

        latest: dict[str, Any] = {}
        # Transient local, as sim_node offers it: a run over before discovery matched this
        # subscription is still seen to end (its last status), and only the newest is kept.
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

        status_qos = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        node.create_subscription(
            SimStatus, topics.SIM_STATUS, lambda m: latest.update(status=m), status_qos
        )
        started = time.monotonic()
        deadline = started + args.start_timeout
        try:
            run.start(
                "mic_record",
                [
                    executable("mic_controller", "mic_record"),
                    "-o",
                    mcap,
                    "--scenario",
                    scenario.name,
                    # /sim/sensors repeats the separate sensor topics (recorded) tick by tick.
                    # (With --separate-topics after-command the recording's latency comes from
                    # /sim/status: recording /sim/sensors too gave the lever's gain back.)
                    "--exclude",
                    f"^{topics.SIM_SENSORS}$",
                ],
                recorder_cpus,
            )
            run.start(
                "sim_node",
                [
                    executable("mic_sim_bridge", "sim_node"),
                    "--ros-args",
                    "-p",
                    f"scenario:={scenario_file}",
                    "-p",
                    f"mode:={'realtime' if args.realtime else 'lockstep'}",
                    "-p",
                    f"max_ticks:={ticks}",
                    "-p",
                    "status_period_ticks:=100",
                    "-p",
                    f"wait:={args.sim_wait}",
                    "-p",
                    "start_after_subscriber:=mic_record",
                    # Real time starts its clock at mic_node's first command, not while the
                    # controller still starts up (lockstep waits for it anyway).
                    "-p",
                    f"start_after_command:={str(args.realtime).lower()}",
                    "-p",
                    f"timing_report:={out_dir / 'sim_timing.json'}",
                    "-p",
                    f"clock_period_ticks:={args.clock_every}",
                    "-p",
                    f"separate_after_command:={str(args.separate_topics == 'after-command').lower()}",
                ],
                sim_cpus,
            )
            mic_args = [
                "-p",
                f"scenario:={scenario_file}",
                "-p",
                f"law:={law}",
                "-p",
                "use_sim_time:=true",
            ]
            if args.estimator:
                mic_args += ["-p", f"estimator:={args.estimator}"]
            if args.controller_tick == "timer":
                mic_args += ["-p", "tick_source:=timer"]
            # The bridge takes the stamped /mic/effort_command; the per-arm topics (the
            # ros2_control interface real hardware listens on) would only add traffic.
            mic_args += ["-p", "publish_per_arm:=false"]
            # One sensor message per tick (/sim/sensors) instead of 3 + n_arms; and no first
            # command before the recorder is matched to mic_node's outputs (lockstep: no tick).
            mic_args += ["-p", "sensor_input:=sim_sensors", "-p", "wait_for_subscriber:=mic_record"]
            # All three start together: the bridge sends no sensors before the recorder
            # subscribes to them (start_after_subscriber), and mic_node no command before the
            # recorder subscribes to its outputs (wait_for_subscriber), so none goes unrecorded.
            run.start(
                "mic_node",
                [executable("mic_controller", "mic_node"), "--ros-args", *mic_args],
                mic_cpus,
            )
            wait_for_recorder(node, run, deadline, scenario)
            progress = Progress(duration)
            # The first status mic_run sees can come seconds into the run (its subscription
            # matches the bridge's publisher whenever discovery gets to it): the real-time
            # factor counts from that status's tick, not from tick 0.
            sim_started = None
            started_tick = 0
            seen_s = wall = 0.0
            # The recorder and the nodes' event threads become SCHED_BATCH once the commands
            # flow: while the recorder discovers and subscribes to the nodes' topics it must
            # not wait behind them (in real time the bridge runs on meanwhile, and a recorder
            # held back past the publishers' queue depth, 100 ms, loses messages).
            scheduling_pending = True
            while not stop["now"]:
                rclpy.spin_once(node, timeout_sec=0.1)
                failed = run.failed_child()
                if failed is not None:
                    progress.done()
                    raise ChildFailedError(
                        child_failure(
                            run, failed, node, latest, scenario, stop, sim_started is not None
                        )
                    )
                status = latest.get("status")
                if status is None or status.tick == 0:  # not started: the start deadline holds
                    if time.monotonic() > deadline:
                        what = (
                            "published no status"
                            if status is None
                            else "got no command from mic_node"
                        )
                        raise RunError(
                            f"the simulator {what} within --start-timeout {args.start_timeout:g} s"
                        )
                    if status is None:
                        continue
                if status.tick > 0 and sim_started is None:
                    sim_started, started_tick = time.monotonic(), status.tick
                if scheduling_pending and status.commands_accepted > 0:
                    scheduling_pending = False
                    if args.cpu_placement.endswith("-apart"):
                        run.set_batch("mic_record")
                    if args.event_threads == "batch":
                        # Fast DDS's event thread of each node (dds.ev.*), woken at every
                        # reliable sample sent (its nack-suppression timer is restarted),
                        # runs when the node waits instead of preempting it mid-tick.
                        run.set_batch("sim_node", "dds.ev.")
                        run.set_batch("mic_node", "dds.ev.")
                rate = scenario.physics.control_rate_hz
                wall = time.monotonic() - sim_started if sim_started is not None else 0.0
                seen_s = (status.tick - started_tick) / rate  # sim time since that status
                progress.show(
                    status.tick / rate, seen_s / wall if seen_s > 0 and wall > 0 else None
                )
                if status.tick >= ticks:
                    break
            progress.done()
        except ChildFailedError as exc:
            codes = run.stop_all()
            raise ChildFailedError(
                f"{exc}\n{recording_after_failure(mcap, codes)}\n"
                f"mic_run: logs: {out_dir}/{{sim_node,mic_node,mic_record}}.log"
            ) from None
        except BaseException:  # any failure, ours or rclpy's: no child may be left running
            run.stop_all()
            raise
        finally:
            node.destroy_node()
            rclpy.shutdown()
        codes = run.stop_all()
    interrupted = stop["now"]
    bad = {n: c for n, c in codes.items() if c != 0}
    print(f"mic_run: {'interrupted; ' if interrupted else ''}recording: {mcap}")
    print(f"mic_run: logs: {out_dir}/{{sim_node,mic_node,mic_record}}.log")
    if bad:
        details = "\n".join(
            f"  {n} {describe_exit(c)}:\n{next(ch for ch in run.children if ch.name == n).tail()}"
            for n, c in bad.items()
        )
        raise RunError(f"a child did not stop cleanly:\n{details}")
    if not interrupted:
        print(f"mic_run: {closing_timing(out_dir / 'sim_timing.json', duration, seen_s, wall)}")
    if not args.no_analyze and mcap.exists():
        report = subprocess.run(
            [str(executable("mic_controller", "mic_analyze")), str(mcap), "--json"],
            capture_output=True,
            text=True,
            check=False,
        )
        if report.returncode == 0:
            (out_dir / "metrics.json").write_text(report.stdout)
            print_headline(report.stdout)
        else:
            print(
                f"mic_run: mic_analyze could not read the run:\n{report.stderr.strip()}",
                file=sys.stderr,
            )
    return 130 if interrupted else 0


HEADLINE = ("t_contact_s", "e_final_m", "fc_min_n", "fc_pp_n", "osc_freq_hz", "f_applied_max_n")


def print_headline(report: str) -> None:
    try:
        data = json.loads(report)
    except json.JSONDecodeError:
        return
    runs = data.get("runs", [data]) if isinstance(data, dict) else data
    for run in runs:
        metrics = run.get("metrics", run) if isinstance(run, dict) else {}
        shown = {k: metrics[k] for k in HEADLINE if k in metrics}
        if not shown:
            shown = {k: v for k, v in list(metrics.items())[:8] if not isinstance(v, dict | list)}
        print("mic_run: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in shown.items()))


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    stop = {"now": False}

    def request_stop(signum: int, _frame: object) -> None:
        if not stop["now"]:
            print("\nmic_run: stopping (the recording is kept)...", file=sys.stderr, flush=True)
        stop["now"] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        return execute(args, stop)
    except RunError as exc:
        print(f"mic_run: {exc}", file=sys.stderr)
        return exc.status


if __name__ == "__main__":
    sys.exit(main())
