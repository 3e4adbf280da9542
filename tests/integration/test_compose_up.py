"""`docker compose up` for real: the image built offline, the services as containers on host
networking in lockstep, the gait set from the host with the zenoh CLI, a killed container
brought back by its restart policy, and the MCAP in the runs folder read back.

Exactly the README's Docker section: docker/engine.sh, docker/build-offline.sh, then
`docker-compose -f compose.yaml -f compose.offline.yaml up` (here with `-d`, a project name, a
free port, lockstep and no scenario)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from vaeloco.credentials import make
from vaeloco.gait_metrics import swing_runs
from vaeloco.launcher import free_port
from vaeloco.report import DT_S, load_run
from vaeloco.services.recorder.spool import SPOOL_SUFFIX
from vaeloco.shared.keys import Keys
from vaeloco.shared.messages import GaitParams, RobotState, decode
from vaeloco.shared.model_paths import DEFAULT_MODEL
from vaeloco.shared.vae_model import load_model
from vaeloco.shared.zenoh_settings import ZenohSettings

ROOT = Path(__file__).resolve().parents[2]
ZENOH_CLI = Path(sys.executable).with_name("zenoh")
WALK_S = 8.0  # robot seconds per commanded swing

pytestmark = pytest.mark.timeout(1500)


def sh(*argv: str, timeout_s: float = 900, env: dict | None = None,
       check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s,
                            env=os.environ | (env or {}))
    if check and result.returncode != 0:
        raise AssertionError(f"{' '.join(argv)} exited {result.returncode}:\n"
                             f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return result


def compose_command() -> list[str]:
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    return ["docker", "compose"]


class Stack:
    """One compose project on a free router port, watched through a Zenoh client session."""

    def __init__(self, runs_dir: Path) -> None:
        self.port = free_port()
        self.project = f"vaeloco-test-{os.getpid()}"
        self.foxglove_port = free_port()
        # The README's step: the logins, made into the folder compose mounts at /credentials.
        self.credentials = make(runs_dir / "credentials", f"tcp/127.0.0.1:{self.port}",
                                mount_path="/credentials")
        self.env = {"VAELOCO_PORT": str(self.port), "VAELOCO_LOCKSTEP": "1",
                    "VAELOCO_RUNS_DIR": str(runs_dir),
                    "VAELOCO_CREDENTIALS_DIR": str(self.credentials),
                    "VAELOCO_FOXGLOVE_PORT": str(self.foxglove_port)}
        self.keys = Keys("anymal_b")
        self.states: list[RobotState] = []
        self.gaits: list[GaitParams] = []

    def compose(self, *args: str, timeout_s: float = 300) -> subprocess.CompletedProcess:
        return sh(*compose_command(), "-p", self.project, "-f", "compose.yaml", "-f",
                  "compose.offline.yaml", *args, env=self.env, timeout_s=timeout_s)

    def open_session(self) -> None:
        settings = ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{self.port}",),
                                 listen=(), credentials=self.credentials)
        deadline = time.monotonic() + 60
        while True:
            try:
                self.session = zenoh.open(settings.to_config())
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        self.session.declare_subscriber(
            self.keys.state, lambda s: self.states.append(decode(s.payload.to_bytes(),
                                                                 RobotState)))
        self.session.declare_subscriber(
            self.keys.gait, lambda s: self.gaits.append(decode(s.payload.to_bytes(),
                                                               GaitParams)))

    def alive(self, service: str) -> bool:
        replies = self.session.liveliness().get(self.keys.alive(service), timeout=1.0)
        return any(reply.ok is not None for reply in replies)

    def wait_until(self, what: str, condition, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                logs = self.compose("logs", "--tail", "20").stdout[-4000:]
                raise AssertionError(f"timed out waiting for {what}\n{logs}")
            time.sleep(0.2)

    def walk(self, robot_s: float) -> None:
        start = len(self.states)
        self.wait_until(f"{robot_s} s of robot time",
                        lambda: len(self.states) - start >= robot_s / DT_S, 120 + 20 * robot_s)

    def put_gait(self, request: dict) -> None:
        sh(str(ZENOH_CLI), "--config", str(self.credentials / "user.json5"), "put", "-k",
           self.keys.gait_set, "-v", json.dumps(request), timeout_s=60)

    def container(self, service: str) -> str:
        return self.compose("ps", "-q", service).stdout.strip()

    def inspect(self, container: str, template: str) -> str:
        return sh("docker", "inspect", "-f", template, container).stdout.strip()


@pytest.fixture(scope="module")
def image() -> None:
    sh("bash", "docker/engine.sh", timeout_s=600)
    sh("bash", "docker/build-offline.sh", timeout_s=1800)


def test_compose_up_walks_takes_gait_from_the_host_and_restarts_a_killed_service(
        image, tmp_path: Path) -> None:
    amplitude = float(load_model(DEFAULT_MODEL).latent.drive_amplitude)
    stack = Stack(tmp_path)
    try:
        stack.compose("up", "-d", "--scale", "scenario=0")
        stack.open_session()
        stack.wait_until("every service's liveliness token", lambda: all(
            stack.alive(s) for s in ("recorder", "operator", "wbc", "planner", "monitor",
                                     "foxglove", "sim")), 180)
        stack.walk(2.0)  # standing

        stack.put_gait({"amplitude": amplitude, "swing_s": 0.3})
        stack.wait_until("the operator to apply swing 0.3 s", lambda: any(
            abs(g.swing_s - 0.3) < 1e-9 and abs(g.amplitude - amplitude) < 1e-6
            for g in stack.gaits), 60)
        stack.walk(WALK_S)
        stack.put_gait({"swing_s": 0.2})
        stack.wait_until("the operator to apply swing 0.2 s",
                         lambda: any(abs(g.swing_s - 0.2) < 1e-9 for g in stack.gaits), 60)
        stack.walk(WALK_S)

        planner = stack.container("planner")
        restarts = int(stack.inspect(planner, "{{.RestartCount}}"))
        os.kill(int(stack.inspect(planner, "{{.State.Pid}}")), signal.SIGKILL)  # a crash
        stack.wait_until("the restart policy to bring the planner back", lambda: int(
            stack.inspect(planner, "{{.RestartCount}}")) > restarts and stack.alive("planner"),
            180)
        stack.walk(3.0)
        stack.compose("stop", "-t", "120", timeout_s=400)
    finally:
        if hasattr(stack, "session"):
            stack.session.close()
        stack.compose("down", "-t", "5", timeout_s=300)
    assert not sh("docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project="
                  f"{stack.project}").stdout.strip(), "containers left behind"

    spools = sorted(p.name for p in tmp_path.glob(f"*{SPOOL_SUFFIX}"))
    assert not spools, f"the recorder's log form did not finish (spool kept): {spools}"
    (mcap,) = tmp_path.glob("*.mcap")
    run = load_run(mcap)
    height = run.states["base_pos_world"][:, 2]
    assert run.states.ticks > (2 * WALK_S + 5) / DT_S * 0.9
    print(f"{run.states.ticks} states logged, base {height.min():.3f}-{height.max():.3f} m")
    assert height.min() > 0.4, f"the robot fell: base down to {height.min():.3f} m"
    contact = run.states["contact"]
    swing = run.gait["swing_s"]
    for commanded in (0.3, 0.2):
        measured = [(b - a) * DT_S for _, a, b in swing_runs(contact)
                    if abs(swing[a] - commanded) < 1e-9 and (b - a) * DT_S > 0.05]
        assert len(measured) >= 8, (commanded, measured)
        median = float(np.median(measured))
        print(f"swing {commanded} s: measured median {median:.4f} s over {len(measured)}")
        assert abs(median - commanded) < 0.15 * commanded, (commanded, median)
