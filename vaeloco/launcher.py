"""``vaeloco up``: a Zenoh router on loopback and each service as its own OS process.

Start order: router, recorder, operator, wbc, planner, monitor (with a planner), scenario (if
any), then the sim last, so that the recorder sees the very first state. Each service is
awaited through its liveliness token before the next starts. The run ends when the sim has
simulated ``--duration`` seconds (or on Ctrl-C); then the services stop in reverse order with
SIGTERM (SIGKILL only for one that ignores it), the recorder last so it keeps everything, and
the MCAP path is printed.

Access control is on by default: the router authenticates every session and enforces the ACL
of :mod:`vaeloco.shared.zenoh_access`, and every service is its client, logged in as itself,
with credentials made in a temporary folder (removed at the end) or the ``--credentials``
folder; the user's login and the zenoh-cli command it takes are printed at start-up.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

import vaeloco
from vaeloco.credentials import for_launch, remove, user_hint
from vaeloco.services.planner.recipe import DEVIATION_ENVVARS, NO_DEVIATIONS, Deviations
from vaeloco.services.recorder.node import run_file_name
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import DEFAULT_RECIPE, Error, encode
from vaeloco.shared.zenoh_access import USER
from vaeloco.shared.zenoh_settings import ZenohSettings

STOP_TIMEOUT_S = 10.0
RECORDER_STOP_TIMEOUT_S = 300.0  # it writes out its whole backlog first: nothing is lost


def free_port() -> int:
    """A TCP port on loopback that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def port_is_free(port: int) -> bool:
    """Nothing listens on 127.0.0.1:``port`` (connections of an earlier run still in TIME_WAIT
    do not count: the router binds with SO_REUSEADDR too)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def wait_for_port(port: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port} after {timeout_s} s")


def service_command(service: str, robot: str, *extra: str) -> list[str]:
    """The ``vaeloco run`` command line of one service (the same one compose runs)."""
    return [sys.executable, "-m", "vaeloco.cli", "run", service, "--robot", robot, *extra]


@dataclass
class LaunchPlan:
    """What ``vaeloco up`` starts, in order, with each service's extra arguments."""

    robot: str
    duration_s: float | None
    record_dir: Path | None
    lockstep: bool = False
    planner: str | None = "vae"  # None: no planner, no WBC (the drives hold the freeze pose)
    monitor: bool = True  # the ELBO monitor (with a planner only; the robot never needs it)
    # The monitor's reactive cadence (halve the swing for 1.5 s on a disturbance): off by
    # default, detect only (the constant-cadence demo; the square already walks 150 ms swings,
    # which halved would leave the operator's 0.1 s minimum).
    monitor_respond: bool = False
    scenario: str | None = "square"  # timed gait requests (vaeloco.services.scenario); None: none
    model_path: Path | None = None  # VAE of planner, monitor and scenario; None: the default
    recipe: str = DEFAULT_RECIPE  # the VAE planner's latent recipe (paper: z[d] only)
    deviations: Deviations = Deviations()  # the VAE planner's departures from the paper (ours)
    foxglove_port: int | None = None  # the live Foxglove view on ws://127.0.0.1:<port>; None: off
    drive_hold_s: float | None = None  # how long the drives hold without commands; None: theirs
    # The router checks logins and every service is its client (zenoh_access.py says why);
    # off: an open system of peers. The credentials folder, or None: temporary ones.
    access_control: bool = True
    credentials: Path | None = None
    services: list[tuple[str, list[str]]] = field(default_factory=list)
    mcap_path: Path | None = None

    def build(self) -> None:
        if self.record_dir is not None:
            self.mcap_path = self.record_dir / run_file_name(self.robot)
            self.services.append(("recorder", ["--out", str(self.record_dir),
                                               "--file-name", self.mcap_path.name]))
        if self.foxglove_port is not None:
            self.services.append(("foxglove", ["--ws-port", str(self.foxglove_port)]))
        lockstep_args = ["--lockstep"] if self.lockstep else []
        recipe = ["--recipe", self.recipe] if self.planner == "vae" else []
        vae_options = self.deviations.planner_args() if self.planner == "vae" else []
        self.services.append(("operator", ["--planner-mode", self.planner or "stand", *recipe,
                                           *vae_options, *self._model_args()]))
        if self.planner is not None:
            self.services.append(("wbc", list(lockstep_args)))
            self.services.append(("planner", ["--planner-mode", self.planner, *recipe,
                                              *vae_options, *self._model_args()]))
            if self.monitor:
                respond = [] if self.monitor_respond else ["--no-respond"]
                self.services.append(("monitor", [*respond, *self._model_args()]))
        if self.scenario is not None:
            self.services.append(("scenario", ["--scenario", self.scenario,
                                               *self._model_args()]))
        sim_args = list(lockstep_args)
        if self.duration_s is not None:
            sim_args += ["--duration", f"{self.duration_s:g}"]
        if self.drive_hold_s is not None:
            sim_args += ["--drive-hold-s", f"{self.drive_hold_s:g}"]
        self.services.append(("sim", sim_args))

    def _model_args(self) -> list[str]:
        return [] if self.model_path is None else ["--model", str(self.model_path)]


def service_environment(zenoh_env: dict[str, str]) -> dict[str, str]:
    """This process's environment for a service, with its Zenoh settings and without the VAE
    planner's deviation variables (the planner gets those as options, or not at all); MuJoCo's
    GL is off unless the user chose one (no service renders)."""
    env = {name: value for name, value in os.environ.items()
           if name not in DEVIATION_ENVVARS.values()}
    if vaeloco.RENDERING_DEFAULTED:
        env["MUJOCO_GL"] = "disable"
    return env | zenoh_env


class Launcher:
    def __init__(self, plan: LaunchPlan, port: int, verbose: bool = False) -> None:
        self.plan = plan
        self.port = port
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.verbose = verbose
        self.processes: list[tuple[str, subprocess.Popen]] = []
        self.commands: dict[str, list[str]] = {}  # each service's command line, to restart it
        self.keys = Keys(plan.robot)
        self._env = service_environment(ZenohSettings(connect=(self.endpoint,)).as_env())
        self.credentials: Path | None = None  # what the router checks, once running
        self._temporary_credentials = False

    def client_settings(self, user: str) -> ZenohSettings:
        """A client session of this launcher's router, logged in as ``user`` if it checks."""
        return ZenohSettings(mode="client", connect=(self.endpoint,), listen=(),
                             credentials=self.credentials, user=user)

    def _log_in(self) -> None:
        """With access control: the credentials, and every service a client logging in."""
        if self.plan.access_control:
            self.credentials, self._temporary_credentials = for_launch(self.plan.credentials,
                                                                       self.endpoint)
            self._env = service_environment(self.client_settings(USER).as_env())

    def _spawn(self, name: str, argv: list[str]) -> subprocess.Popen:
        stdout = None if self.verbose else subprocess.DEVNULL
        proc = subprocess.Popen(argv, env=self._env, stdout=stdout, stderr=None,
                                start_new_session=True)
        self.processes.append((name, proc))
        self.commands.setdefault(name, argv)  # the first command line: what a restart reuses
        return proc

    def respawn(self, name: str, restarts: int) -> subprocess.Popen:
        """Start a dead service again with its command (a recorder on a new file, so the one it
        was writing stays for ``vaeloco log recover``)."""
        argv = list(self.commands[name])
        if name == "recorder" and "--file-name" in argv:
            i = argv.index("--file-name") + 1
            argv[i] = f"{Path(self.commands[name][i]).stem}_restart{restarts}.mcap"
        # In the dead one's place, so that the stop order stays the start order reversed (the
        # recorder and the router last).
        position = next(i for i, (n, _) in enumerate(self.processes) if n == name)
        proc = self._spawn(name, argv)
        self.processes.pop()
        self.processes[position] = (name, proc)
        start_at_realtime_priority(name, proc.pid)
        return proc

    def _wait_alive(self, session: zenoh.Session, service: str, proc: subprocess.Popen,
                    timeout_s: float = 60.0) -> None:
        key = self.keys.alive(service)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"{service} exited with code {proc.returncode} while starting")
            if any(reply.ok is not None for reply in session.liveliness().get(key, timeout=0.5)):
                return
            time.sleep(0.05)
        raise TimeoutError(f"{service} did not show its liveliness token within {timeout_s} s")

    @contextlib.contextmanager
    def running(self) -> Iterator[None]:
        try:
            self._log_in()
            self._spawn("router", [sys.executable, "-m", "vaeloco.cli", "router",
                                   "--listen", self.endpoint])
            wait_for_port(self.port, 30.0)
            if self.credentials is not None:
                print(user_hint(self.credentials, self.endpoint, self.plan.robot), flush=True)
            with contextlib.closing(zenoh.open(self.client_settings(USER).to_config())) as session:
                for service, extra in self.plan.services:
                    proc = self._spawn(service, service_command(service, self.plan.robot, *extra))
                    self._wait_alive(session, service, proc)
                    print(f"  {service} up (pid {proc.pid})", flush=True)
            yield
        finally:
            self.stop()
            if self._temporary_credentials and self.credentials is not None:
                remove(self.credentials)

    def supervise(self, poll_s: float = 0.2) -> int:
        """Keep every service up until the sim exits (the run is over); returns its exit code.

        A service that dies is restarted after a back-off (1, 2, 4 ... 30 s, as compose's
        ``restart: unless-stopped`` does), said in the log and on ``launcher/error``; one that
        died ``MAX_RESTARTS`` times within ``RESTART_WINDOW_S`` is given up on and the run
        fails. The sim is not restarted: a robot does not reboot mid-run.
        """
        watch = Supervisor(self, poll_s)
        settings = self.client_settings("launcher")
        with contextlib.closing(zenoh.open(settings.to_config())) as session:
            watch.error_pub = session.declare_publisher(self.keys.error("launcher"))
            return watch.run()

    def stop(self) -> None:
        """SIGTERM in reverse start order (recorder and router last); SIGKILL stragglers."""
        for name, proc in reversed(self.processes):
            if proc.poll() is None:
                if name in ("recorder", "router"):
                    time.sleep(0.3)  # let in-flight messages reach the recorder
                proc.send_signal(signal.SIGTERM)
                timeout_s = RECORDER_STOP_TIMEOUT_S if name == "recorder" else STOP_TIMEOUT_S
                try:
                    proc.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    print(f"  {name} ignored SIGTERM for {timeout_s:g} s: killing", flush=True)
                    proc.kill()
                    proc.wait()
        self.processes.clear()


def start_at_realtime_priority(name: str, pid: int) -> None:
    """A restarted control service starts at the SCHED_FIFO priority it will run at (it sets the
    same itself once up): its start-up (imports, model, QP set-up: ~3 s of CPU) is then not
    starved by normal processes while the drives hold the robot. Measured before: a restarted
    WBC took 10-14 s to come up beside the running stack, and over 20 s (the drives' default
    hold) with a test suite beside it. Where real-time scheduling is not allowed: unchanged."""
    from vaeloco.shared.runtime import REALTIME_PRIORITIES

    if name not in REALTIME_PRIORITIES:
        return
    with contextlib.suppress(AttributeError, OSError):  # not allowed here, or gone already
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITIES[name]))


MAX_RESTARTS = 5  # deaths of one service within RESTART_WINDOW_S before the run gives up
RESTART_WINDOW_S = 60.0
MAX_BACKOFF_S = 30.0
NOT_RESTARTED = ("sim", "scenario")  # the robot itself; the scenario would replay its requests


class Supervisor:
    """Restarts the launcher's dead services with back-off; see :meth:`Launcher.supervise`."""

    def __init__(self, launcher: Launcher, poll_s: float) -> None:
        self.launcher = launcher
        self.poll_s = poll_s
        self.error_pub: zenoh.Publisher | None = None
        self.deaths: dict[str, list[float]] = {}
        self.due_s: dict[str, float] = {}  # service -> when to restart it
        self._error_seq = 0

    def report(self, key_service: str, reason: str) -> None:
        print(f"  {reason}", flush=True)
        if self.error_pub is not None:
            self._error_seq += 1
            self.error_pub.put(encode(Error(service="launcher", seq=self._error_seq,
                                            key=self.launcher.keys.alive(key_service),
                                            reason=reason)))

    def run(self) -> int:
        while True:
            now = time.monotonic()
            for name, proc in list(self.launcher.processes):
                code = proc.poll()
                if code is None or name in self.due_s:
                    continue
                if name == "sim":
                    return code
                if name in NOT_RESTARTED:
                    continue
                deaths = [t for t in self.deaths.get(name, []) if now - t < RESTART_WINDOW_S]
                deaths.append(now)
                self.deaths[name] = deaths
                if len(deaths) > MAX_RESTARTS:
                    raise RuntimeError(f"{name} exited {len(deaths)} times within "
                                       f"{RESTART_WINDOW_S:g} s (last code {code}): giving up")
                backoff_s = min(MAX_BACKOFF_S, 2.0 ** (len(deaths) - 1))
                self.due_s[name] = now + backoff_s
                self.report(name, f"{name} exited with code {code}: restarting in "
                                  f"{backoff_s:g} s (restart {len(deaths)})")
            for name, due_s in list(self.due_s.items()):
                if now >= due_s:
                    del self.due_s[name]
                    proc = self.launcher.respawn(name, len(self.deaths[name]))
                    self.report(name, f"{name} restarted (pid {proc.pid})")
            time.sleep(self.poll_s)


def scenario_amplitude(model_path: Path | None = None) -> float:
    """The drive amplitude a scenario walks with: the one the VAE found in its training data."""
    from vaeloco.services.planner.vae_planner import DEFAULT_MODEL
    from vaeloco.shared.vae_model import load_model

    latent = load_model(model_path or DEFAULT_MODEL).latent
    if latent is None:
        raise ValueError(f"{model_path or DEFAULT_MODEL}: checkpoint has no drive dimension")
    return float(latent.drive_amplitude)


def up(robot: str, duration_s: float | None, record_dir: Path | None, port: int,
       lockstep: bool = False, planner: str | None = "stand", scenario: str | None = None,
       model_path: Path | None = None, monitor_respond: bool = False,
       recipe: str = DEFAULT_RECIPE, verbose: bool = False,
       foxglove_port: int | None = None, access_control: bool = True,
       credentials: Path | None = None, drive_hold_s: float | None = None,
       deviations: Deviations = NO_DEVIATIONS) -> Path | None:
    """Run the whole system; returns the MCAP path when recording.

    Without ``duration_s`` a scenario runs for its own length, and anything else until Ctrl-C.
    """
    if duration_s is None and scenario is not None:
        from vaeloco.services.scenario.core import duration_s as scenario_duration_s
        from vaeloco.services.scenario.core import scenario_steps

        duration_s = scenario_duration_s(scenario_steps(scenario, 1.0))
    if port == 0:
        port = free_port()
    elif not port_is_free(port):
        raise RuntimeError(f"port {port} on 127.0.0.1 is taken (another router?); "
                           "pass --port 0 to pick a free one")
    plan = LaunchPlan(robot, duration_s, record_dir, lockstep, planner, scenario=scenario,
                      model_path=model_path, monitor_respond=monitor_respond, recipe=recipe,
                      foxglove_port=foxglove_port, access_control=access_control,
                      credentials=credentials, drive_hold_s=drive_hold_s,
                      deviations=deviations)
    plan.build()
    launcher = Launcher(plan, port, verbose)
    recipe_note = ", recipe " + deviations.label(recipe) if planner == "vae" else ""
    print(f"vaeloco up: {robot}, planner {planner}{recipe_note}, router on {launcher.endpoint}",
          flush=True)
    if foxglove_port is not None:
        print(f"live view: Foxglove -> Open connection -> ws://127.0.0.1:{foxglove_port}",
              flush=True)
    interrupted = False
    with launcher.running():
        what = f"{duration_s:g} s" if duration_s is not None else "until Ctrl-C"
        print(f"running {what}", flush=True)
        try:
            code = launcher.supervise()
            if code != 0:
                raise RuntimeError(f"sim exited with code {code}")
        except KeyboardInterrupt:
            interrupted = True
    if interrupted:
        print("interrupted: services stopped", flush=True)
    if plan.mcap_path is not None:
        print(f"MCAP: {plan.mcap_path}", flush=True)
    return plan.mcap_path
