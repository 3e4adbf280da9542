"""The ``vaeloco`` command line."""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from vaeloco.services.planner.recipe import DEVIATION_ENVVARS, Deviations
from vaeloco.services.scenario.core import SCENARIOS
from vaeloco.shared.messages import DEFAULT_RECIPE, LATENT_RECIPES
from vaeloco.shared.model_paths import DEFAULT_MODEL, ORIGINAL_MODEL
from vaeloco.shared.robots import ROBOT_NAMES
from vaeloco.shared.runtime import configure_logging
from vaeloco.shared.vae_filter import CUTOFF_HZ

PLANNERS = ("vae", "stand", "expert", "none")  # "none": neither planner nor WBC (freeze drives)
robot_option = click.option("--robot", type=click.Choice(ROBOT_NAMES), default="anymal_b",
                            show_default=True, help="Which robot (also the key prefix).")
credentials_option = click.option(
    "--credentials", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
    envvar="VAELOCO_CREDENTIALS",
    help="Folder made by `vaeloco credentials make` (also $VAELOCO_CREDENTIALS); without it "
         "the session logs in as nobody, which only an open router accepts.")
judged_recipe_option = click.option(  # the recipe a checkpoint is judged or measured with
    "--recipe", type=click.Choice(LATENT_RECIPES), default=DEFAULT_RECIPE, show_default=True,
    help="Latent recipe of the VAE planner.")
def vae_deviation_options(service: bool = False) -> Callable:
    """The VAE planner's options that depart from the paper (ours, all off by default), handed
    to the command as one ``deviations`` (:class:`Deviations`). On ``vaeloco run planner``
    (``service``) each also reads $VAELOCO_<NAME> (compose sets them); on ``up`` and
    ``evaluate`` only the command line counts, so a stray variable cannot make the launcher's
    planner differ from what it printed."""

    def envvar(name: str) -> str | None:
        return DEVIATION_ENVVARS[name] if service else None

    def also(name: str) -> str:
        return f"; also ${envvar(name)}" if service else ""

    options = [
        click.option(
            "--cadence-map", is_flag=True, envvar=envvar("cadence_map"),
            help="VAE planner: drive at the swing the checkpoint's measured cadence map gives "
                 "for the commanded one (ours; `vaeloco calibrate-cadence` makes the map"
                 f"{also('cadence_map')})."),
        click.option(
            "--joint-lead-s", type=click.FloatRange(0.0, 0.045), default=0.0, show_default=True,
            envvar=envvar("joint_lead_s"),
            help="VAE planner: track the decoded joint angles this far ahead (ours; 0.03 brings "
                 "the encoder's trot lag into 90 ± 30° at a cost, BENCHMARKS.md"
                 f"{also('joint_lead_s')})."),
        click.option(
            "--twist-feedback-per-s", type=click.FloatRange(0.0, 5.0), default=0.0,
            show_default=True, envvar=envvar("twist_feedback_per_s"),
            help="VAE planner: add the integral of the commanded minus the measured base twist, "
                 "times this gain, to the decoder's action (ours; 1.0 tracks a steady twist, "
                 f"BENCHMARKS.md{also('twist_feedback_per_s')})."),
        click.option(
            "--stand-at-zero-amplitude", is_flag=True, envvar=envvar("stand_at_zero_amplitude"),
            help="VAE planner: at amplitude 0 plan all four feet in stance, whatever the contact "
                 "predictor says (ours; the time-scaled 125/256 needs it to stand, BENCHMARKS.md"
                 f"{also('stand_at_zero_amplitude')})."),
        click.option(
            "--latent-cutoff-hz", type=click.FloatRange(1.0, 100.0), default=CUTOFF_HZ,
            show_default=True, envvar=envvar("latent_cutoff_hz"),
            help="VAE planner: the latent trajectory's low-pass cut-off (the paper's 10 Hz, "
                 "§IV-C; higher cuts its 22.5 ms delay, BENCHMARKS.md"
                 f"{also('latent_cutoff_hz')})."),
    ]

    def decorate(command: Callable) -> Callable:
        @functools.wraps(command)
        def with_deviations(**kwargs: Any) -> Any:
            chosen = {f.name: kwargs.pop(f.name) for f in dataclasses.fields(Deviations)}
            return command(deviations=Deviations(**chosen), **kwargs)

        for option in reversed(options):
            with_deviations = option(with_deviations)
        return with_deviations

    return decorate


@click.group()
@click.option("--log-level", default="INFO", show_default=True,
              type=click.Choice(["DEBUG", "INFO", "WARNING", "ERROR"]))
def main(log_level: str) -> None:
    """vaeloco: quadruped locomotion on a learned gait space, as Zenoh services over MuJoCo."""
    configure_logging(log_level)


@main.command()
@robot_option
@click.option("--duration", type=float, default=None,
              help="Seconds of robot time to run (default: the scenario's length; without a "
                   "scenario until Ctrl-C).")
@click.option("--record", "record_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Folder for the run's MCAP file.")
@click.option("--port", type=int, default=7447, show_default=True,
              help="Router port on 127.0.0.1 (0: pick a free one).")
@click.option("--lockstep", is_flag=True, help="Sim waits for each command (repeatable runs).")
@click.option("--planner", type=click.Choice(PLANNERS), default="vae", show_default=True,
              help="Plan source; 'none' runs neither planner nor WBC (freeze drives).")
@click.option("--scenario", type=click.Choice(SCENARIOS), default=None,
              help="Timed gait requests and pushes (default: 'square' with the VAE planner, "
                   "'none' otherwise; 'push': a trot and one sideways push).")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None, help="VAE checkpoint (default: the shipped default model).")
@click.option("--monitor-respond", is_flag=True,
              help="Let the monitor halve the swing for 1.5 s on a disturbance (default: "
                   "detect only).")
@click.option("--recipe", type=click.Choice(LATENT_RECIPES), default=DEFAULT_RECIPE,
              show_default=True,
              help="VAE planner: write z[d] only (paper §III-B) or the quadrature phase dims too "
                   "(ours).")
@vae_deviation_options()
@click.option("--verbose", is_flag=True, help="Show the services' standard output.")
@click.option("--foxglove", "foxglove_port", type=click.IntRange(1, 65535), is_flag=False,
              flag_value=8765, default=None,
              help="Also serve the live Foxglove view (ws://127.0.0.1:8765, or the port given).")
@click.option("--credentials", type=click.Path(file_okay=False, path_type=Path), default=None,
              envvar="VAELOCO_CREDENTIALS",
              help="Credentials folder to use, made there if empty (also $VAELOCO_CREDENTIALS; "
                   "default: fresh ones in a temporary folder, removed at the end).")
@click.option("--no-access-control", is_flag=True,
              help="No authentication and no ACL: any process that reaches the router may "
                   "drive the robot (services run as peers, as in the tests).")
@click.option("--drive-hold-s", type=click.FloatRange(0.0, 600.0), default=None,
              help="How long the drives hold the pose without commands before damping "
                   "(default: the sim's 20 s).")
def up(robot: str, duration: float | None, record_dir: Path | None, port: int, lockstep: bool,
       planner: str, scenario: str | None, model_path: Path | None, monitor_respond: bool,
       recipe: str, deviations: Deviations, verbose: bool, foxglove_port: int | None,
       credentials: Path | None, no_access_control: bool, drive_hold_s: float | None) -> None:
    """Start a router and every service as its own process, run, stop, print the MCAP path.

    The default is the demo: the VAE planner walks a square while the gait changes.
    """
    from vaeloco.launcher import up as launch

    if duration is not None and duration <= 0:
        raise click.BadParameter("must be positive", param_hint="--duration")
    if scenario is None:
        scenario = "square" if planner == "vae" else "none"
    if scenario != "none" and planner not in ("vae", "expert"):
        raise click.BadParameter(f"a scenario needs a walking planner (vae or expert), "
                                 f"not {planner!r}", param_hint="--scenario")
    if planner == "vae":
        from vaeloco.shared.model_paths import DEFAULT_MODEL

        _check_cadence_map(model_path or DEFAULT_MODEL, recipe, deviations.cadence_map)
    try:
        launch(robot, duration, record_dir, port, lockstep=lockstep,
               planner=None if planner == "none" else planner,
               scenario=None if scenario == "none" else scenario, model_path=model_path,
               monitor_respond=monitor_respond, recipe=recipe, verbose=verbose,
               foxglove_port=foxglove_port, access_control=not no_access_control,
               credentials=credentials, drive_hold_s=drive_hold_s, deviations=deviations)
    except (RuntimeError, TimeoutError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None


@main.command()
@click.option("--listen", default="tcp/127.0.0.1:7447", show_default=True,
              help="Endpoint the router listens on.")
@credentials_option
def router(listen: str, credentials: Path | None) -> None:
    """A Zenoh router (what the eclipse/zenoh container is in compose); with credentials it
    authenticates every session and enforces the ACL (shared/zenoh_access.py)."""
    import signal
    import threading

    import zenoh

    from vaeloco.shared.runtime import REALTIME_PRIORITIES, log, set_scheduling
    from vaeloco.shared.zenoh_settings import router_settings

    # Clients reach each other through the router: it is on the sim -> WBC -> sim path, so it
    # runs at the sim's priority (before the session opens, so Zenoh's threads inherit it).
    set_scheduling("realtime", REALTIME_PRIORITIES["sim"])
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = zenoh.open(router_settings(listen, credentials).to_config())
    log.info("router listening on %s, %s", listen,
             "open (no credentials)" if credentials is None else f"credentials {credentials}")
    stop.wait()
    session.close()


@main.group()
def credentials() -> None:
    """Zenoh logins: one per service, and `user` for people and tools."""


@credentials.command("make")
@click.argument("directory", type=click.Path(file_okay=False, path_type=Path))
@click.option("--connect", default="tcp/127.0.0.1:7447", show_default=True,
              help="The router endpoint written into each client configuration.")
@click.option("--mount-path", default=None,
              help="Where a router container sees DIRECTORY (router.json5 names its dictionary "
                   "there), e.g. /credentials in compose (default: DIRECTORY itself).")
def credentials_make(directory: Path, connect: str, mount_path: str | None) -> None:
    """Fresh random passwords, the router's dictionary and each identity's client file."""
    from vaeloco.credentials import make

    make(directory, connect, mount_path)
    click.echo(f"credentials in {directory}: `vaeloco up --credentials {directory}`, "
               f"`zenoh --config {directory / 'user.json5'} put ...`")


def service_options(function):
    """What every ``vaeloco run <service>`` takes: the robot and how it reaches Zenoh."""
    for option in reversed((
            robot_option,
            click.option("--mode", "zenoh_mode", type=click.Choice(["peer", "client"]),
                         default=None, help="Zenoh mode (default: $VAELOCO_ZENOH_MODE or peer)."),
            click.option("--connect", default=None,
                         help="Zenoh endpoints, comma separated (default: $VAELOCO_ZENOH_CONNECT "
                              "or tcp/127.0.0.1:7447)."),
            click.option("--listen", default=None,
                         help="Zenoh endpoints to listen on (default: $VAELOCO_ZENOH_LISTEN or "
                              "tcp/127.0.0.1:0 for a peer)."),
            credentials_option)):
        function = option(function)
    return function


def _service_environment(service: str, zenoh_mode: str | None, connect: str | None,
                         listen: str | None, credentials: Path | None) -> None:
    """The flags become the environment the service's runtime reads (flags win over it); the
    service logs in as itself."""
    import os

    from vaeloco.shared.zenoh_settings import (
        ENV_CONNECT,
        ENV_CREDENTIALS,
        ENV_LISTEN,
        ENV_MODE,
        ENV_USER,
    )

    for env, value in ((ENV_MODE, zenoh_mode), (ENV_CONNECT, connect), (ENV_LISTEN, listen),
                       (ENV_CREDENTIALS, None if credentials is None else str(credentials))):
        if value:
            os.environ[env] = value
    os.environ[ENV_USER] = service


lockstep_option = click.option(
    "--lockstep", is_flag=True, envvar="VAELOCO_LOCKSTEP",
    help="Lockstep: the sim waits for each command, the WBC for each tick's plan "
         "(also $VAELOCO_LOCKSTEP=1).")
model_option = click.option(
    "--model", "model_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None, help="VAE checkpoint (default: the shipped default model).")
recipe_option = click.option(
    "--recipe", type=click.Choice(LATENT_RECIPES), default=DEFAULT_RECIPE, show_default=True,
    envvar="VAELOCO_RECIPE",
    help="The VAE planner's latent recipe: z[d] only (paper §III-B) or the quadrature phase "
         "dims too (ours); also $VAELOCO_RECIPE.")


@main.group()
def run() -> None:
    """Run one service alone (what each compose container runs); with credentials it logs in
    as the service's own identity."""


@run.command("sim")
@service_options
@lockstep_option
@click.option("--duration", type=float, default=None, help="Seconds of robot time to run.")
@click.option("--friction", type=click.FloatRange(0.0, 5.0, min_open=True), default=0.8,
              show_default=True, help="Ground friction coefficient.")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")
@click.option("--drive-hold-s", type=click.FloatRange(0.0, 600.0), default=None,
              help="How long the drives hold the pose once commands stop, before damping "
                   "(default 20 s).")
def run_sim(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
            credentials: Path | None, lockstep: bool, duration: float | None, friction: float,
            seed: int, drive_hold_s: float | None) -> None:
    """The MuJoCo robot: sim/state and sim/clock out; wbc/command, sim/push, sim/reset in."""
    _service_environment("sim", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.sim.node import main as sim_main

    sim_main(robot, lockstep=lockstep, duration_s=duration, friction=friction, seed=seed,
             drive_hold_s=drive_hold_s)


@run.command("planner")
@service_options
@click.option("--planner-mode", type=click.Choice(["stand", "expert", "vae"]), default="stand",
              show_default=True, help="Which plan source.")
@model_option
@recipe_option
@vae_deviation_options(service=True)
@click.option("--sway-lateral", type=click.FloatRange(0.0, 0.15), default=0.0,
              help="stand: lateral sway amplitude, m.")
@click.option("--sway-yaw", type=click.FloatRange(0.0, 0.5), default=0.0,
              help="stand: yaw sway amplitude, rad.")
@click.option("--sway-hz", type=click.FloatRange(0.01, 2.0), default=0.5, show_default=True,
              help="stand: sway frequency, Hz.")
@click.option("--lift-leg", type=click.Choice(["LF", "RF", "LH", "RH"]), default=None,
              help="stand: stand on three legs, lifting this foot 10 cm.")
def run_planner(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                credentials: Path | None, planner_mode: str, model_path: Path | None,
                recipe: str, deviations: Deviations, sway_lateral: float, sway_yaw: float,
                sway_hz: float, lift_leg: str | None) -> None:
    """The plan source (stand, expert or VAE): planner/plan (and planner/latent) out."""
    _service_environment("planner", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.planner.node import main as planner_main
    from vaeloco.services.planner.stand import StandPlannerConfig

    planner_main(robot, planner_mode, StandPlannerConfig(
        sway_lateral_m=sway_lateral, sway_yaw_rad=sway_yaw, sway_frequency_hz=sway_hz,
        lift_leg=lift_leg), model_path=None if model_path is None else str(model_path),
        recipe=recipe, deviations=deviations)


@run.command("wbc")
@service_options
@lockstep_option
def run_wbc(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
            credentials: Path | None, lockstep: bool) -> None:
    """The whole-body QP: sim/state and planner/plan in, wbc/command out."""
    _service_environment("wbc", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.wbc.node import main as wbc_main

    wbc_main(robot, lockstep=lockstep)


@run.command("monitor")
@service_options
@model_option
@click.option("--threshold", type=float, default=None,
              help="ELBO threshold (default: monitor.json beside the checkpoint).")
@click.option("--no-respond", is_flag=True,
              help="Detect only, no cadence override (constant cadence).")
def run_monitor(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                credentials: Path | None, model_path: Path | None, threshold: float | None,
                no_respond: bool) -> None:
    """The ELBO monitor: monitor/elbo, monitor/event and monitor/override out."""
    _service_environment("monitor", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.monitor.core import MonitorConfig
    from vaeloco.services.monitor.node import main as monitor_main

    model = {} if model_path is None else {"model_path": model_path}
    monitor_main(robot, MonitorConfig(threshold=threshold, respond=not no_respond, **model))


@run.command("operator")
@service_options
@click.option("--planner-mode", type=click.Choice(["stand", "expert", "vae"]), default="vae",
              show_default=True, help="Whose gait envelope to enforce.")
@model_option
@recipe_option
@vae_deviation_options(service=True)
def run_operator(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                 credentials: Path | None, planner_mode: str, model_path: Path | None,
                 recipe: str, deviations: Deviations) -> None:
    """The one writer of the gait: operator/gait/set in (refused outside the envelope
    measured for the planner with this recipe and these deviations), operator/gait out."""
    _service_environment("operator", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.operator.node import main as operator_main

    operator_main(robot, planner_mode, model_path, recipe, deviations=deviations)


@run.command("recorder")
@service_options
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs"), show_default=True, help="Output folder.")
@click.option("--file-name", default=None, help="File name (default: robot + time).")
def run_recorder(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                 credentials: Path | None, out_dir: Path, file_name: str | None) -> None:
    """Every message into one MCAP file."""
    _service_environment("recorder", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.recorder.node import main as recorder_main

    recorder_main(robot, out_dir, file_name)


@run.command("scenario")
@service_options
@click.option("--scenario", "scenario_name", type=click.Choice(SCENARIOS), default="square",
              show_default=True, help="Which timed gait requests to send.")
@model_option
def run_scenario(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                 credentials: Path | None, scenario_name: str, model_path: Path | None) -> None:
    """Timed gait requests to the operator, on robot time."""
    _service_environment("scenario", zenoh_mode, connect, listen, credentials)
    from vaeloco.launcher import scenario_amplitude
    from vaeloco.services.scenario.core import scenario_steps
    from vaeloco.services.scenario.node import main as scenario_main

    scenario_main(robot, scenario_steps(scenario_name, scenario_amplitude(model_path)))


@run.command("foxglove")
@service_options
@click.option("--ws-host", default="127.0.0.1", show_default=True, envvar="VAELOCO_FOXGLOVE_HOST",
              help="WebSocket address to serve on (also $VAELOCO_FOXGLOVE_HOST).")
@click.option("--ws-port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="WebSocket port (0: any free one).")
def run_foxglove(robot: str, zenoh_mode: str | None, connect: str | None, listen: str | None,
                 credentials: Path | None, ws_host: str, ws_port: int) -> None:
    """The live Foxglove view: every message on a WebSocket, as the log has it."""
    _service_environment("foxglove", zenoh_mode, connect, listen, credentials)
    from vaeloco.services.foxglove.node import main as foxglove_main

    foxglove_main(robot, ws_host, ws_port)


@main.group()
def log() -> None:
    """Inspect and repair MCAP logs."""


@log.command("info")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def log_info(path: Path, as_json: bool) -> None:
    """Channels, message counts, rates and sequence gaps of a log."""
    from vaeloco.services.recorder.log_tools import format_summary, summarize, summary_json

    try:
        summaries = summarize(path)
    except Exception as exc:  # the mcap reader raises many types for a damaged file
        raise click.ClickException(f"cannot read {path}: {exc} "
                                   "(a killed writer? try `vaeloco log recover`)") from None
    click.echo(summary_json(summaries) if as_json else format_summary(path, summaries))


@log.command("export")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--parquet", "parquet_dir", type=click.Path(file_okay=False, path_type=Path),
              required=True, help="Folder for one Parquet file per channel.")
def log_export(path: Path, parquet_dir: Path) -> None:
    """Write every channel of a log as a table (robot time, one column per value)."""
    from vaeloco import log as run_log

    try:
        written = run_log.export_parquet(run_log.load(path), parquet_dir)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"wrote {len(written)} tables to {parquet_dir}")


@log.command("recover")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("dst", type=click.Path(dir_okay=False, path_type=Path))
def log_recover(src: Path, dst: Path) -> None:
    """Rewrite every complete record of a truncated log into a finished file."""
    from vaeloco.services.recorder.log_tools import recover

    if src.resolve() == dst.resolve():
        raise click.BadParameter("must differ from SRC", param_hint="DST")
    report = recover(src, dst)
    click.echo(f"recovered {report.messages} messages on {report.channels} channels into {dst}"
               + (f" (input truncated: {report.reason})" if report.truncated else ""))


@main.command()
@robot_option
@click.option("--force", nargs=3, type=float, required=True, help="Force on the base, N, world.")
@click.option("--duration", type=float, default=0.1, show_default=True, help="Seconds.")
@click.option("--fall-test", is_flag=True,
              help="Push even beyond what the robot was measured to survive (it may fall).")
@click.option("--connect", default="tcp/127.0.0.1:7447", show_default=True)
@credentials_option
def push(robot: str, force: tuple[float, float, float], duration: float, fall_test: bool,
         connect: str, credentials: Path | None) -> None:
    """Push the simulated robot's base (e.g. --force 0 80 0 --duration 0.1). A push larger
    than the robot's measured survivable limits needs --fall-test (the sim refuses it)."""
    _put_message(robot, connect, credentials, "push",
                 {"force_world": list(force), "duration_s": duration, "fall_test": fall_test})


@main.command()
@robot_option
@click.option("--x", "x_m", type=float, default=0.0)
@click.option("--y", "y_m", type=float, default=0.0)
@click.option("--yaw", "yaw_rad", type=float, default=0.0)
@click.option("--connect", default="tcp/127.0.0.1:7447", show_default=True)
@credentials_option
def reset(robot: str, x_m: float, y_m: float, yaw_rad: float, connect: str,
          credentials: Path | None) -> None:
    """Put the simulated robot back in its nominal stance."""
    _put_message(robot, connect, credentials, "reset",
                 {"x_m": x_m, "y_m": y_m, "yaw_rad": yaw_rad})


@main.group(invoke_without_command=True)
@robot_option
@click.option("--minutes", type=click.FloatRange(min=0.01), default=60.0, show_default=True,
              help="Minutes of expert trotting to generate.")
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: data/<robot>).")
@click.option("--episode-s", type=click.FloatRange(min=1.0), default=60.0, show_default=True)
@click.option("--resample-s", type=click.FloatRange(min=0.5), default=5.0, show_default=True,
              help="Seconds between twist command resamples.")
@click.option("--swings", "swings", default="0.5", show_default=True,
              help="Comma-separated swing durations [s], one per episode in turn (the paper's "
                   "dataset: 0.5 only; more are for measuring cadence coverage).")
@click.option("--stances", "stances", default="0.075", show_default=True,
              help="Comma-separated full-support durations [s]: one for every swing (the "
                   "paper's 0.075), or one per swing in --swings' order.")
@click.pass_context
def dataset(ctx: click.Context, robot: str, minutes: float, workers: int, seed: int,
            out: Path | None, episode_s: float, resample_s: float, swings: str,
            stances: str) -> None:
    """Generate the VAE's training data with the expert planner (sim + expert + WBC in one
    process per worker, lockstep); `vaeloco dataset info DIR` summarises one."""
    if ctx.invoked_subcommand is not None:
        return
    from vaeloco.dataset import generate_dataset

    out = out or Path("data") / robot
    swings_s = _swings(swings)
    card = generate_dataset(robot, minutes, workers, seed, out, episode_s=episode_s,
                            resample_s=resample_s, swings_s=swings_s,
                            stances_s=_stances(stances, swings_s))
    click.echo(f"dataset in {out}: {card['counts']['episodes_kept']} episodes kept")


def _swings(text: str) -> tuple[float, ...]:
    """``--swings`` parsed and checked against the gait contract's swing range."""
    from vaeloco.dataset import check_swings

    try:
        return check_swings(tuple(float(part) for part in text.split(",") if part.strip()))
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--swings") from exc


def _stances(text: str, swings_s: tuple[float, ...]) -> tuple[float, ...]:
    """``--stances`` parsed and checked against the swings and the gait contract's range."""
    from vaeloco.dataset import check_stances

    try:
        return check_stances(tuple(float(part) for part in text.split(",") if part.strip()),
                             swings_s)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--stances") from exc


@dataset.command("info")
@click.argument("path", type=click.Path(exists=True, file_okay=False, path_type=Path))
def dataset_info_command(path: Path) -> None:
    """Summarise a dataset's card."""
    from vaeloco.dataset import dataset_info

    click.echo(dataset_info(path))


@main.command()
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              required=True, help="Dataset folder (episode_*.npz).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Run folder, e.g. training/anymal_b_l125_w256 (model, card, state, milestones).")
@click.option("--latent", type=click.IntRange(1, 512), default=125, show_default=True)
@click.option("--width", type=click.IntRange(8, 2048), default=256, show_default=True)
@click.option("--n-states", type=click.IntRange(2, 400), default=80, show_default=True,
              help="Encoder window length N.")
@click.option("--stride", type=click.IntRange(1, 8), default=2, show_default=True,
              help="r = f_c / f_enc (2: 200 Hz).")
@click.option("--steps", type=click.IntRange(1), default=1_000_000, show_default=True,
              help="Total gradient steps (paper §IV-B: 1e6); a resumed run continues up to this.")
@click.option("--batch", type=click.IntRange(1), default=256, show_default=True)
@click.option("--detach-bce", is_flag=True, help="Stop the BCE gradient at z (paper §V-B).")
@click.option("--contact-target", type=click.Choice(["measured", "planned"]), default="measured",
              show_default=True,
              help="BCE target: the contacts the robot measured (paper §III) or the expert's plan.")
@click.option("--no-std-floors", is_flag=True,
              help="Standardise with the data's own std, as the paper (default: each feature's "
                   "std floored, shared/features.py).")
@click.option("--force-noise-std", type=click.FloatRange(0.0, 10.0), default=0.0,
              show_default=True,
              help="Gaussian noise (standardised units) on the encoder's foot-force inputs in "
                   "training (ours; 0: off, as the paper).")
@click.option("--checkpoint-every", type=click.IntRange(1000), default=5000, show_default=True,
              help="Steps between checkpoints of the model and the resumable state.")
@click.option("--threads", type=click.IntRange(1, 64), default=1, show_default=True,
              help="torch CPU threads.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--no-resume", is_flag=True, help="Start over even if a checkpoint exists.")
@click.option("--device", default="auto", show_default=True, help="auto, cpu or cuda.")
def train(data: Path, out: Path, latent: int, width: int, n_states: int, stride: int, steps: int,
          batch: int, detach_bce: bool, contact_target: str, no_std_floors: bool,
          force_noise_std: float, checkpoint_every: int, threads: int, seed: int,
          no_resume: bool, device: str) -> None:
    """Train (or resume) the VAE on an expert dataset; OUT holds the model, its card, metrics,
    the resumable state and the milestones (20k, 100k, 300k, 1e6 steps)."""
    from vaeloco.shared.vae import VaeConfig
    from vaeloco.train import TrainConfig
    from vaeloco.train import train as train_vae

    config = TrainConfig(model=VaeConfig(latent=latent, width=width, n_states=n_states,
                                         stride=stride, detach_bce=detach_bce),
                         steps=steps, batch=batch, seed=seed, contact_target=contact_target,
                         std_floors=not no_std_floors, force_noise_std=force_noise_std,
                         checkpoint_every=checkpoint_every,
                         device=device, threads=threads)
    path = train_vae(data, out, config, resume=not no_resume)
    click.echo(f"model: {path}")


@main.command()
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False,
              path_type=Path), default=ORIGINAL_MODEL,
              show_default=True)
@click.option("--swing", "swing_s", type=click.FloatRange(0.05, 1.0), default=0.25,
              show_default=True, help="Swing duration, s.")
@click.option("--stance", "stance_s", type=click.FloatRange(0.0, 0.5), default=0.05,
              show_default=True, help="Full-support time, s.")
@click.option("--amplitude", type=float, default=None,
              help="Drive amplitude (default: the dataset's).")
@click.option("--seconds", type=click.FloatRange(0.1, 60.0), default=4.0, show_default=True)
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="PNG of the decoded joints and the predicted gait diagram.")
def decode(model_path: Path, swing_s: float, stance_s: float, amplitude: float | None,
           seconds: float, plot: Path | None) -> None:
    """Decode a drive signal open loop (no robot) and plot the gait it makes."""
    from vaeloco.decode import contact_timing, decode_open_loop

    result = decode_open_loop(model_path, swing_s=swing_s, stance_s=stance_s,
                              amplitude=amplitude, seconds=seconds, plot=plot)
    click.echo(json.dumps(contact_timing(result.contact_prob), default=float, indent=2))
    if plot is not None:
        click.echo(f"plot: {plot}")


@main.command()
@robot_option
@click.option("--minutes", type=click.FloatRange(0.01, 60.0), default=2.0, show_default=True,
              help="Minutes of nominal walking (robot time; paper: 2).")
@click.option("--planner", "planner_mode", type=click.Choice(["vae", "expert"]), default="vae",
              show_default=True, help="Which planner walks.")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False,
              path_type=Path), default=DEFAULT_MODEL,
              show_default=True)
@click.option("--commands", type=click.Choice(["random", "none"]), default="random",
              show_default=True, help="Twist commands: the dataset's random ones, or none.")
@click.option("--margin", type=click.FloatRange(0.0, 10.0), default=0.2, show_default=True,
              help="Threshold = (1 + margin) x the nominal maximum.")
@click.option("--swing", "swing_s", type=click.FloatRange(0.1, 0.6), default=None,
              help="Swing duration to walk at, s (default: the planner's nominal one).")
@click.option("--seed", type=int, default=0, show_default=True)
def calibrate(robot: str, minutes: float, planner_mode: str, model_path: Path, commands: str,
              margin: float, swing_s: float | None, seed: int) -> None:
    """Walk nominally in-process and store the monitor's ELBO threshold beside the model."""
    from vaeloco.calibrate import calibrate as run_calibration

    try:
        result = run_calibration(robot, minutes, planner_mode, model_path, seed, commands, margin,
                                 swing_s=swing_s)
    except RuntimeError as exc:
        raise click.ClickException(str(exc)) from None
    stats = result["stats"]["elbo"]
    click.echo(f"nominal ELBO over {result['samples']} samples: min {stats['min']:.2f}, "
               f"p50 {stats['p50']:.2f}, p99 {stats['p99']:.2f}, max {stats['max']:.2f}")
    click.echo(f"threshold {result['threshold']:.1f} (paper: {result['paper_threshold']}) "
               f"written to {result['path']}")


@main.command("evaluate")
@click.argument("model_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                required=False)
@robot_option
@judged_recipe_option
@vae_deviation_options()
@click.option("--quick", is_flag=True, help="A small budget: three cadences, short windows.")
@click.option("--stance-per-swing", type=click.FloatRange(0.0, 1.0), default=None,
              help="Swing rows at full support = this × their swing (0.15: the dataset's duty "
                   "at every cadence); default: the dataset's 0.075 s.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: runs/evaluate/<model>_<recipe>[_cadence]).")
def evaluate_command(model_path: Path | None, robot: str, recipe: str, deviations: Deviations,
                     quick: bool, stance_per_swing: float | None, out_dir: Path | None) -> None:
    """Closed-loop evaluation of a checkpoint (lockstep, in-process): the swing range that
    walks, full support, stand and resume, mid-swing change, twist, the encoder's trot phase."""
    from vaeloco.evaluate import EvaluationConfig, evaluate, markdown, write_evaluation
    from vaeloco.shared.model_paths import DEFAULT_MODEL

    model_path = model_path or DEFAULT_MODEL
    _check_cadence_map(model_path, recipe, deviations.cadence_map)
    config = (EvaluationConfig.quick if quick else EvaluationConfig)(
        robot=robot, recipe=recipe, stance_per_swing=stance_per_swing, **deviations.as_dict())
    result = evaluate(model_path, config)
    out_dir = out_dir or (Path("runs") / "evaluate"
                          / f"{model_path.parent.name}_{recipe}{deviations.folder_suffix()}")
    path = write_evaluation(result, out_dir)
    click.echo(markdown(result))
    click.echo(f"written: {path} (+ .md, .png)")


def _check_cadence_map(model_path: Path, recipe: str, cadence_map: bool) -> None:
    """With ``--cadence-map``, the map must exist and be valid (else a clear usage error)."""
    if not cadence_map:
        return
    from vaeloco.shared.cadence_map import load_cadence_map

    try:
        load_cadence_map(model_path, recipe)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--cadence-map") from None


@main.command("calibrate-cadence")
@click.argument("model_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                required=False)
@robot_option
@judged_recipe_option
def calibrate_cadence_command(model_path: Path | None, robot: str, recipe: str) -> None:
    """Measure a checkpoint's cadence map (lockstep, in-process, 2-3 min): the robot's
    swing at each of 12 drive swings, written as cadence_<recipe>.json beside the model."""
    from vaeloco.cadence_calibration import calibrate_cadence, table
    from vaeloco.shared.cadence_map import cadence_map_path
    from vaeloco.shared.model_paths import DEFAULT_MODEL

    model_path = model_path or DEFAULT_MODEL
    try:
        data = calibrate_cadence(model_path, recipe, robot)
    except ValueError as exc:
        raise click.ClickException(f"no cadence map: {exc}") from None
    click.echo(table(data))
    click.echo(f"written: {cadence_map_path(model_path, recipe)}")


@main.command("envelope")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False,
              path_type=Path), default=None, help="VAE checkpoint (default: the shipped one).")
@robot_option
@judged_recipe_option
@vae_deviation_options()
@click.option("--swing", "swing_s", type=(float, float), default=None,
              help="Candidate swing range, s (default: the model's envelope file, else the "
                   "message contract's range).")
@click.option("--moving-swing-max", "moving_swing_max_s", type=float, default=None,
              help="Candidate slowest swing at which a twist is allowed, s.")
@click.option("--stance", "stance_s", type=(float, float), default=None,
              help="Candidate full-support range, s.")
@click.option("--amplitude", type=(float, float), default=None,
              help="Candidate walking drive amplitudes (0 = stand is always in).")
@click.option("--vx", "vx_max_mps", type=float, default=None, help="Candidate |vx| limit, m/s.")
@click.option("--vy", "vy_max_mps", type=float, default=None, help="Candidate |vy| limit, m/s.")
@click.option("--wz", "wz_max_radps", type=float, default=None,
              help="Candidate |wz| limit, rad/s.")
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True)
@click.option("--write", is_flag=True,
              help="If every corner walked, write the envelope beside the model (the operator "
                   "enforces it).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Results folder (default: runs/envelope/<model>_<recipe>).")
def envelope_command(model_path: Path | None, robot: str, recipe: str, deviations: Deviations,
                     swing_s: tuple[float, float] | None, moving_swing_max_s: float | None,
                     stance_s: tuple[float, float] | None,
                     amplitude: tuple[float, float] | None, vx_max_mps: float | None,
                     vy_max_mps: float | None, wz_max_radps: float | None, workers: int,
                     write: bool, out_dir: Path | None) -> None:
    """Walk every combination of a gait envelope's limits (lockstep, in-process, the whole
    walking system) and report which corners walk; --write stores an envelope that holds."""
    import dataclasses
    from datetime import UTC, datetime

    from vaeloco.envelope import CornerRunConfig, markdown_table, measure, summary
    from vaeloco.services.operator.envelope import envelope_for, envelope_path
    from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results

    model_path = model_path or DEFAULT_MODEL
    _check_cadence_map(model_path, recipe, deviations.cadence_map)
    candidate, _ = envelope_for("vae", model_path, recipe, deviations)
    given = {"swing_s": swing_s, "moving_swing_max_s": moving_swing_max_s, "stance_s": stance_s,
             "amplitude": amplitude, "vx_max_mps": vx_max_mps, "vy_max_mps": vy_max_mps,
             "wz_max_radps": wz_max_radps}
    try:
        candidate = dataclasses.replace(candidate, **{k: v for k, v in given.items()
                                                      if v is not None})
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None
    outside = [f"{name} {value}" for name, value in given.items() if value is not None
               and not _inside_contract(name, value)]
    if outside:
        raise click.BadParameter("outside the GaitParams contract: " + ", ".join(outside))
    config = CornerRunConfig(robot=robot, model_path=model_path, recipe=recipe,
                             deviations=deviations)
    results = measure(candidate, config, workers=workers)
    table = markdown_table(results)
    walked = sum(r.walked for r in results)
    out_dir = out_dir or (Path("runs") / "envelope"
                          / f"{model_path.parent.name}_{recipe}{deviations.folder_suffix()}")
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"envelope": candidate.to_json(),
              "config": {**dataclasses.asdict(config), "model_path": path_for_results(model_path)},
              **summary(results)}
    (out_dir / "corners.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    (out_dir / "corners.md").write_text(table + "\n")
    click.echo(table)
    click.echo(f"{walked} of {len(results)} corners walked; written: {out_dir / 'corners.json'}"
               " (+ .md)")
    if write:
        if walked != len(results):
            raise click.ClickException("not every corner walked: no envelope written")
        date = datetime.now(UTC).date().isoformat()
        measured = dataclasses.replace(candidate, source=(
            f"vaeloco envelope --recipe {recipe} {' '.join(deviations.planner_args())}".rstrip()
            + f": all {len(results)} corners walked in lockstep, {date}"))
        path = envelope_path(model_path, recipe, deviations)
        measured.save(path)
        click.echo(f"envelope written: {path}")


def _inside_contract(name: str, value: float | tuple[float, float]) -> bool:
    from vaeloco.shared.messages import GaitParams

    field_name = {"vx_max_mps": "vx", "vy_max_mps": "vy", "wz_max_radps": "wz",
                  "moving_swing_max_s": "swing_s"}.get(name, name)
    spec = GaitParams.field_specs()[field_name]
    values = value if isinstance(value, tuple) else (value,)
    return all(spec.low <= v <= spec.high for v in values)


@main.group()
def experiment() -> None:
    """The monitor's experiments (paper §V-H, §V-I), in-process, lockstep."""


@experiment.command("push")
@robot_option
@click.option("--planner", "planner_mode", type=click.Choice(["vae", "expert"]), default="vae",
              show_default=True, help="Which planner walks.")
@click.option("--forces", default="50,100,150,200,250,300,350,400", show_default=True,
              help="Lateral push sizes for 0.1 s, N, comma separated.")
@click.option("--trials", type=click.IntRange(1, 50), default=3, show_default=True,
              help="Trials per push size (different gait phases).")
@click.option("--observe", "observe_s", type=click.FloatRange(0.5, 30.0), default=3.0,
              show_default=True, help="Seconds after the push without a fall = survived.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("runs/experiment_push.json"), show_default=True)
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("runs/experiment_push.png"), show_default=True)
def experiment_push(robot: str, planner_mode: str, forces: str, trials: int, observe_s: float,
                    out: Path, plot: Path) -> None:
    """Largest lateral push survived at constant swing 313 / 250 ms and reactive from 250 ms."""
    from vaeloco.experiment import push_experiment

    try:
        values = [float(f) for f in forces.split(",") if f.strip()]
    except ValueError:
        raise click.BadParameter("comma-separated numbers", param_hint="--forces") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        result = push_experiment(values, trials, planner_mode, robot, observe_s=observe_s,
                                 out=out, plot=plot)
    except RuntimeError as exc:
        raise click.ClickException(str(exc)) from None
    for name, summary in result["summary"].items():
        click.echo(f"{name}: largest push survived {summary['largest_push_survived_n']} N; "
                   f"survival {summary['survival_by_force']}")
    click.echo(f"results: {out}, plot: {plot}")


@experiment.command("transfer")
@click.option("--planner", "planner_mode", type=click.Choice(["vae", "expert"]), default="vae",
              show_default=True, help="Which planner walks.")
@click.option("--samples", type=click.IntRange(100, 10**6), default=25_000, show_default=True,
              help="KL and reconstruction samples per robot (paper: 2.5e4).")
@click.option("--swing", "swing_s", type=click.FloatRange(0.1, 0.6), default=None,
              help="Swing duration, s (default: the planner's nominal one).")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False,
              path_type=Path), default=DEFAULT_MODEL,
              show_default=True)
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("runs/experiment_transfer.json"), show_default=True)
def experiment_transfer(planner_mode: str, samples: int, swing_s: float | None,
                        model_path: Path, out: Path) -> None:
    """KL and reconstruction on ANYmal B and C with the B model; Mann-Whitney U tests."""
    from vaeloco.experiment import transfer_experiment

    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        result = transfer_experiment(samples, planner_mode, model_path, swing_s, out=out)
    except RuntimeError as exc:
        raise click.ClickException(str(exc)) from None
    for name, test in result["mann_whitney_u"].items():
        click.echo(f"{name}: U = {test['U']:.6g}, p = {test['p']:.3g} (median B "
                   f"{test['median_b']:.3f}, C {test['median_c']:.3f}; n = {test['n_b']}, "
                   f"{test['n_c']})")
    click.echo(f"results: {out}")


@main.command()
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: the log's path without .mcap).")
@click.option("--video", "video_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Also film the run from the log (MuJoCo off-screen, 30 fps), "
                                 "e.g. run.mp4.")
@click.option("--fps", type=click.IntRange(1, 120), default=30, show_default=True,
              help="Video frames per second of robot time.")
def report(path: Path, out_dir: Path | None, video_path: Path | None, fps: int) -> None:
    """Plots of a run: gait diagram, swing / full-support durations, twist tracking, latent."""
    from vaeloco.report import report as make_report

    try:
        out, summary = make_report(path, out_dir)
    except (ValueError, KeyError, OSError) as exc:
        raise click.ClickException(f"cannot report on {path}: {exc}") from None
    if video_path is not None:
        from vaeloco.video import render_video

        try:
            frames = render_video(path, video_path, fps=fps)
        except (RuntimeError, ValueError) as exc:
            raise click.ClickException(str(exc)) from None
        click.echo(f"video: {frames} frames at {fps} fps in {video_path}")
    for row in summary.get("by_commanded_swing", []):
        measured = row["measured_swing_median_s"]
        support = row["full_support_median_s"]
        click.echo(f"swing_s {row['swing_s']:.4f}: measured median {measured:.4f} s over "
                   f"{row['swings']} swings, full support median "
                   f"{'-' if support is None else f'{support:.4f}'} s")
    click.echo(f"base height {summary['base_height_m']['min']:.3f}-"
               f"{summary['base_height_m']['max']:.3f} m; plots and summary.json in {out}")


@main.group()
def model() -> None:
    """Inspect trained VAE checkpoints."""


@model.command("info")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                required=False)
def model_info_command(path: Path | None) -> None:
    """The model card and the drive and trot dimensions of a checkpoint (default: the shipped
    planner model)."""
    from vaeloco.model_info import model_info
    from vaeloco.shared.model_paths import DEFAULT_MODEL

    click.echo(f"{path or DEFAULT_MODEL}")
    click.echo(model_info(path or DEFAULT_MODEL))


@model.command("curve")
@click.argument("run_dirs", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("runs/training_curve.png"), show_default=True)
def model_curve_command(run_dirs: tuple[Path, ...], out: Path) -> None:
    """Held-out loss and contact accuracy against steps of training run folders, and the
    closed-loop evaluations of their milestones (`vaeloco evaluate ... --out
    RUN/milestones/step_N/evaluate_RECIPE`)."""
    from vaeloco.evaluate import milestone_table
    from vaeloco.training_curve import plot_curves, read_metrics

    for run_dir in run_dirs:
        last = read_metrics(run_dir)[-1]
        click.echo(f"{run_dir}: step {last['step']}, held-out MSE/element "
                   f"{last['val_mse_per_element']:.4f}, contact accuracy "
                   f"{100 * last['val_contact_accuracy']:.2f} %, {last['wall_s'] / 3600:.2f} h")
        table = milestone_table(run_dir)
        if table is not None:
            click.echo(table)
    click.echo(f"plot: {plot_curves(list(run_dirs), out)}")


@model.command("lags")
@click.argument("model_path", metavar="MODEL",
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              required=True, help="Expert dataset (episode_*.npz), e.g. the checkpoint's own.")
@click.option("--episodes-per-cadence", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for data_lags.json and data_lags.md (default: print only).")
def model_lags_command(model_path: Path, data: Path, episodes_per_cadence: int,
                       out: Path | None) -> None:
    """The encoder's trot dim against its drive dim on the expert's own data, per cadence: the
    open-loop yardstick of `vaeloco evaluate`'s trot lag."""
    from vaeloco.data_lags import DataLagConfig, data_lags, markdown

    try:
        result = data_lags(model_path, data, DataLagConfig(episodes_per_cadence))
    except (ValueError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc)) from None
    _show_and_write(markdown(result), result, out, "data_lags")


@model.command("feature-gap")
@click.argument("model_path", metavar="MODEL",
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              required=True, help="Expert dataset (episode_*.npz), e.g. the checkpoint's own.")
@click.option("--swing", "swing_s", type=click.FloatRange(0.1, 0.6), required=True,
              help="A swing of the dataset, s: the expert walks it, so does the closed loop.")
@click.option("--stance", "stance_s", type=click.FloatRange(0.0, 0.5), default=None,
              help="The closed loop's full support, s (default: the operator's).")
@judged_recipe_option
@click.option("--cadence-map", is_flag=True, help="Drive at the checkpoint's cadence map.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for feature_gap.json and feature_gap.md (default: print only).")
def model_feature_gap_command(model_path: Path, data: Path, swing_s: float,
                              stance_s: float | None, recipe: str, cadence_map: bool,
                              out: Path | None) -> None:
    """Where the closed loop leaves the data: the encoder's state features with the VAE planner
    walking against the expert's at the same cadence and twist (lockstep, in-process)."""
    from vaeloco.feature_gap import feature_gap, markdown

    _check_cadence_map(model_path, recipe, cadence_map)
    try:
        result = feature_gap(model_path, data, swing_s, recipe, cadence_map, stance_s)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        raise click.ClickException(str(exc)) from None
    _show_and_write(markdown(result), result, out, "feature_gap")


def _show_and_write(text: str, result: dict, out: Path | None, stem: str) -> None:
    """Print a result's markdown; with ``out``, also write it and the JSON as ``stem``.*."""
    click.echo(text)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
        (out / f"{stem}.md").write_text(text)
        click.echo(f"written: {out / (stem + '.json')}, {out / (stem + '.md')}")


@main.group()
def gait() -> None:
    """Set or read the gait parameters through the operator."""


@gait.command("set")
@robot_option
@click.option("--swing", "swing_s", type=float, default=None, help="Swing duration, s.")
@click.option("--stance", "stance_s", type=float, default=None, help="Full-support time, s.")
@click.option("--amplitude", type=float, default=None, help="Drive-signal amplitude (0: stand).")
@click.option("--vx", type=float, default=None, help="Forward velocity, m/s (base frame).")
@click.option("--vy", type=float, default=None, help="Lateral velocity, m/s (base frame).")
@click.option("--wz", type=float, default=None, help="Yaw rate, rad/s.")
@click.option("--connect", default="tcp/127.0.0.1:7447", show_default=True)
@credentials_option
def gait_set(robot: str, connect: str, credentials: Path | None, **fields: float | None) -> None:
    """Send a partial update (only the options given), e.g. --swing 0.2 --vx 0.3."""
    from vaeloco.shared.keys import Keys
    from vaeloco.shared.messages import GaitParams, MessageError, decode_patch

    update = {name: value for name, value in fields.items() if value is not None}
    payload = json.dumps(update).encode()
    try:
        decode_patch(payload, GaitParams)  # the operator checks again; fail early and clearly
    except MessageError as exc:
        raise click.ClickException(str(exc)) from None
    with _session(connect, credentials) as session:
        session.put(Keys(robot).gait_set, payload)
    click.echo(f"sent {payload.decode()}")


@gait.command("get")
@robot_option
@click.option("--connect", default="tcp/127.0.0.1:7447", show_default=True)
@credentials_option
def gait_get(robot: str, connect: str, credentials: Path | None) -> None:
    """Print the effective gait parameters (a query to the operator)."""
    from vaeloco.shared.keys import Keys
    from vaeloco.shared.messages import GaitParams, decode, to_json_obj

    with _session(connect, credentials) as session:
        replies = [r for r in session.get(Keys(robot).gait, timeout=2.0) if r.ok is not None]
    if not replies:
        raise click.ClickException("no operator answered (is the system up?)")
    click.echo(json.dumps(to_json_obj(decode(replies[0].ok.payload.to_bytes(), GaitParams))))


def _session(connect: str, credentials: Path | None = None):
    """A client session of the router, logged in as the user with credentials."""
    import contextlib

    import zenoh

    from vaeloco.shared.zenoh_access import USER
    from vaeloco.shared.zenoh_settings import ZenohSettings

    try:
        settings = ZenohSettings(mode="client", connect=(connect,), listen=(),
                                 credentials=credentials, user=USER)
        session = zenoh.open(settings.to_config())
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    except zenoh.ZError as exc:
        raise click.ClickException(f"cannot join {connect} ({exc}): is the system up, and "
                                   "does its router want credentials (--credentials)?") from None
    return contextlib.closing(session)


def _put_message(robot: str, connect: str, credentials: Path | None, topic: str,
                 fields: dict) -> None:
    from vaeloco.shared.keys import Keys
    from vaeloco.shared.messages import MessageError, Push, Reset, encode, from_map

    cls = {"push": Push, "reset": Reset}[topic]
    try:
        msg = from_map({"schema": cls.SCHEMA, "v": cls.VERSION, **fields}, cls)
        if isinstance(msg, Push):  # the sim would refuse it; say so here, where it was typed
            from vaeloco.services.sim.push_limits import push_limits

            push_limits(robot).check(msg)
    except MessageError as exc:
        raise click.ClickException(str(exc)) from None
    keys = Keys(robot)
    key = {"push": keys.push, "reset": keys.reset}[topic]
    with _session(connect, credentials) as session:
        session.put(key, encode(msg))
    click.echo(f"sent {json.dumps(fields)} to {key}")


def _add_experiment_commands() -> None:
    from vaeloco.paper.cli import paper

    main.add_command(paper)


_add_experiment_commands()

if __name__ == "__main__":
    sys.exit(main())


