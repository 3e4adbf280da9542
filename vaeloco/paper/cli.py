"""``vaeloco paper <name>``: one command per experiment of the paper, ``--quick`` for CI."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results

model_option = click.option("--model", "model_path", default=DEFAULT_MODEL, show_default=True,
                            type=click.Path(exists=True, dir_okay=False, path_type=Path),
                            help="VAE checkpoint.")


def out_option(default: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    return click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
                        default=Path(default), show_default=True,
                        help="Folder for the figure and the numbers (JSON).")


@click.group()
def paper() -> None:
    """The paper's experiments from our own runs (figures + JSON; see REPRODUCTION.md)."""


@paper.command("receptive-field")
@model_option
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="Expert dataset (default: a fresh 12 s expert walk).")
@click.option("--quick", is_flag=True, help="A 6 s walk and 128 windows (CI).")
@out_option("paper/receptive_field")
def receptive_field_command(model_path: Path, data: Path | None, quick: bool,
                            out_dir: Path) -> None:
    """Which inputs, and how far back in the window, drive the encoder's gait dims (§V-C)."""
    from vaeloco.paper import receptive_field as rf
    from vaeloco.paper.walks import dataset_episodes, expert_walk
    from vaeloco.shared.vae_model import load_model

    model = load_model(model_path)
    robot = model.card.get("robot", "anymal_b")
    if data is not None and not quick:
        episodes = dataset_episodes(data, limit=4)
    else:
        episodes = [expert_walk(robot, seconds=6.0 if quick else 12.0)]
    try:
        result = rf.receptive_field(model, episodes, robot,
                                    windows_per_episode=128 if quick else 512)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    result["model"] = path_for_results(model_path)
    rf.write(result, out_dir)
    for name, info in result["dims"].items():
        shares = ", ".join(f"{g} {v:.0%}" for g, v in sorted(info["group_share"].items(),
                                                           key=lambda kv: -kv[1]))
        click.echo(f"z[{info['dim']}] ({name}): {shares}; newest quarter of the window "
                   f"{info['window_quarter_share_oldest_to_newest'][-1]:.0%}")
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("gait-statistics")
@model_option
@click.option("--seconds", type=click.FloatRange(1.0, 600.0), default=20.0, show_default=True,
              help="Robot seconds of the VAE planner at each cadence.")
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="Expert dataset whose card's planned-ZMP distribution (all its "
                                 "episodes, random twists included) is set beside ours.")
@click.option("--quick", is_flag=True, help="4 s per cadence, two cadences, 6 s of the expert.")
@out_option("paper/gait_statistics")
def gait_statistics_command(model_path: Path, seconds: float, data: Path | None, quick: bool,
                            out_dir: Path) -> None:
    """Planned ZMP distance to the support line, swing and full-support durations: the VAE
    planner at several cadences against the expert that made the dataset (Figs. 9–10)."""
    from vaeloco.paper import gait_statistics as gs
    from vaeloco.paper.walks import expert_walk

    robot = "anymal_b"
    dataset = [expert_walk(robot, seconds=6.0 if quick else seconds)]
    swings = (0.5, 0.25) if quick else gs.DEFAULT_SWINGS_S
    result = gs.gait_statistics(dataset, robot, swings, 4.0 if quick else seconds, model_path)
    if data is not None:
        result["dataset_card"] = gs.dataset_card_zmp(data)
    gs.write(result, out_dir)
    nan = float("nan")
    for name, run in result["runs"].items():
        z, s, f = run["zmp_distance_m"], run["swing_s"], run["full_support_s"]
        click.echo(f"{name}: ZMP median {1e3 * z.get('median', nan):+.1f} mm "
                   f"(p5..p95 {1e3 * z.get('p5', nan):+.1f}..{1e3 * z.get('p95', nan):+.1f}); "
                   f"swing median {1e3 * s.get('median', nan):.0f} ms; full support "
                   f"median {1e3 * f.get('median', nan):.0f} ms")
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("online-ranges")
@model_option
@click.option("--quick", is_flag=True,
              help="Four short runs: stance 0 and 0.3 s, 1.5x amplitude, vx 0.3 (CI).")
@out_option("paper/online_ranges")
def online_ranges_command(model_path: Path, quick: bool, out_dir: Path) -> None:
    """Full support, step height and step length against their commands (§V-D)."""
    from vaeloco.paper import online_ranges as ranges

    sweeps = ranges.Sweeps.quick() if quick else ranges.Sweeps()
    result = ranges.online_ranges(sweeps, model_path)
    ranges.write(result, out_dir)
    for sweep, rows in result["sweeps"].items():
        for row in rows:
            shown = {k: (None if v is None else round(v, 4)) for k, v in row.items()
                     if k in ("full_support_s", "apex_m", "step_length_m", "swing_s")}
            click.echo(f"{sweep} {row['command']:g}: {shown}"
                       + (f" FELL ({row['fell']})" if row["fell"] else ""))
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("mid-swing")
@model_option
@click.option("--recipe", type=click.Choice(["paper", "quadrature"]), default="quadrature",
              show_default=True, help="Latent recipe of the VAE planner.")
@click.option("--quick", is_flag=True, help="Shorter settling and aftermath (CI).")
@out_option("paper/mid_swing")
def mid_swing_command(model_path: Path, recipe: str, quick: bool, out_dir: Path) -> None:
    """The cadence changed while a foot is in the air: 4 steps/s at take-off to 8 at touch-down
    within one footstep (§I), against its ideal."""
    import dataclasses

    from vaeloco.paper import mid_swing as ms

    config = dataclasses.replace(ms.MidSwingConfig.quick() if quick else ms.MidSwingConfig(),
                                 recipe=recipe)
    result = ms.mid_swing(model_path, config)
    ms.write(result, out_dir)
    changed = result["changed_swing"]
    if changed is None:
        click.echo("no swing was in the air at the request")
    else:
        click.echo(f"changed swing ({changed['leg']}): {1e3 * changed['duration_s']:.1f} ms; "
                   f"ideal {1e3 * changed['ideal_duration_s']:.1f} ms "
                   f"({100 * changed['error']:+.1f} %), the drive's "
                   f"{1e3 * changed['drive_duration_s']:.1f} ms, the plan's "
                   f"{1e3 * changed['planned_duration_s']:.1f} ms; steps/s at take-off "
                   f"{changed['steps_per_s_at_take_off']:.2f}, at touch-down "
                   f"{changed['steps_per_s_at_touch_down']:.2f} (paper: 4 → 8)")
    after = result["swings_after"]
    click.echo(f"after: {after['count']} swings, median {1e3 * after['median_s']:.1f} ms "
               f"({100 * after['error']:+.1f} % of {config.to_swing_s:g} s); fell: "
               f"{result['fell'] or 'no'}")
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("push-latent")
@model_option
@click.option("--force", "force_n", type=click.FloatRange(0.0, 500.0), default=250.0,
              show_default=True, help="Sideways push on the base for 0.1 s [N].")
@click.option("--quick", is_flag=True, help="2 s before and 2 s after the push (CI).")
@out_option("paper/push_latent")
def push_latent_command(model_path: Path, force_n: float, quick: bool, out_dir: Path) -> None:
    """The encoder's gait dims and the ELBO around a push, with and without the reactive
    cadence (Fig. 11)."""
    from vaeloco.paper import push_latent as pl

    timing = {"push_at_s": 2.0, "after_s": 2.0} if quick else {"push_at_s": 3.0, "after_s": 4.0}
    result = pl.push_latent(force_n, model_path=model_path, **timing)
    pl.write(result, out_dir)
    for name, run in result["runs"].items():
        click.echo(f"{name}: ELBO max {run['elbo_before_max']:.1f} before, "
                   f"{run['elbo_after_max']:.1f} after (threshold {run['threshold']:.1f}); "
                   f"swing down to {run['min_swing_s']:g} s; "
                   + ("fell" if run["fell"] else "stood"))
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("transfer")
@click.option("--seconds", type=click.FloatRange(4.0, 600.0), default=48.0, show_default=True,
              help="Robot seconds per run (the demo square walks 47.7 s).")
@click.option("--quick", is_flag=True, help="8 s runs (CI).")
@out_option("paper/transfer")
def transfer_command(seconds: float, quick: bool, out_dir: Path) -> None:
    """ANYmal C with the B model: KL and reconstruction U tests, in real time and in lockstep,
    every run recorded (§V-I)."""
    from vaeloco.paper import transfer as tr

    try:
        result = tr.transfer(8.0 if quick else seconds, out_dir)
    except (RuntimeError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    tr.write(result, out_dir)
    for name, run in result["runs"].items():
        click.echo(f"{name}: {run['samples']} samples, KL median {run['kl_median']:.2f}, "
                   f"reconstruction {run['recon_median']:.1f}, deadline misses "
                   f"{run['deadline_misses']} / {run['ticks']} ({run['miss_percent']:.2f} %)")
    for mode, test in result["mann_whitney_u"].items():
        click.echo(f"{mode}: KL U = {test['kl']['U']:.3g}, p = {test['kl']['p']:.2g}; "
                   f"reconstruction U = {test['recon']['U']:.3g}, p = {test['recon']['p']:.2g}")
    click.echo(f"figure, numbers and the recorded runs in {out_dir}")


@paper.command("bce")
@click.option("--attached", "attached_path", default=DEFAULT_MODEL, show_default=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="The model trained with the BCE through the encoder.")
@click.option("--detached", "detached_path", default=None,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Its twin with the BCE detached (default: trained now into OUT/detached, "
                   "same data, seed, budget and BCE target; resumable).")
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="The dataset the attached model was trained on (to train "
                                 "the twin).")
@click.option("--steps", type=click.IntRange(1), default=None,
              help="The twin's training steps (default: the attached model's).")
@click.option("--quick", is_flag=True,
              help="A 30 s dataset made now, both models trained 1500 steps (CI).")
@out_option("paper/bce_detach")
def bce_command(attached_path: Path, detached_path: Path | None, data: Path | None,
                steps: int | None, quick: bool, out_dir: Path) -> None:
    """BCE through the encoder vs detached: latent maps of predicted stance, the boundary's
    width and angle (§V-B, Figs. 4-5)."""
    from vaeloco.paper import bce_detach as bd
    from vaeloco.paper.walks import expert_walk
    from vaeloco.shared.vae_model import load_model

    if quick:
        paths = bd.train_quick_pair(out_dir / "models")
        attached_path, detached_path = paths["attached"], paths["detached"]
    attached = load_model(attached_path)
    if detached_path is None:
        if data is None:
            raise click.UsageError("give --detached MODEL, or --data DIR to train it")
        detached_path = bd.train_detached_twin(attached, data, out_dir / "detached", steps)
    models = {"attached": attached, "detached": load_model(detached_path)}
    robot = attached.card.get("robot", "anymal_b")
    result = bd.compare(models, [expert_walk(robot, seconds=6.0 if quick else 12.0)], robot,
                        windows_per_episode=256 if quick else 1024)
    result["models"] = {"attached": path_for_results(attached_path),
                        "detached": path_for_results(detached_path)}
    bd.write(result, out_dir)
    for name, run in result["runs"].items():
        click.echo(f"{name} (z[{run['drive_dim']}], z[{run['trot_dim']}]): 10-90 % width "
                   f"{run['width_std']:.3f} std, {run['angle_deg']:.1f} deg off axis")
    click.echo(f"figure and numbers in {out_dir}")


@paper.command("ablation")
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="The expert dataset every cell trains on.")
@click.option("--steps", type=click.IntRange(1), default=20_000, show_default=True,
              help="The training budget of every cell.")
@click.option("--recipe", "recipes", type=click.Choice(["paper", "quadrature"]), multiple=True,
              default=("paper", "quadrature"), show_default=True,
              help="Judge with this recipe (repeat for both).")
@click.option("--cell", "cell_names", multiple=True,
              help="Only this cell, e.g. l6_w64 (repeat; default: the paper's whole grid).")
@click.option("--workers", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Cells trained and judged at once (one thread each).")
@click.option("--runs", type=click.Path(file_okay=False, path_type=Path),
              default=Path("training"), show_default=True,
              help="Training runs whose milestone at the budget is taken for a matching cell.")
@click.option("--quick", is_flag=True,
              help="Two tiny cells (latent 6, widths 32 and 64), a 30 s dataset made now, "
                   "200 steps, judged at the dataset's cadence only (CI).")
@out_option("paper/ablation")
def ablation_command(data: Path | None, steps: int, recipes: tuple[str, ...],
                     cell_names: tuple[str, ...], workers: int, runs: Path, quick: bool,
                     out_dir: Path) -> None:
    """Table I: the latent size x width grid and the window variants, each trained to the same
    budget and judged in closed loop (§V-C); resumable."""
    from dataclasses import replace

    from vaeloco.evaluate import EvaluationConfig
    from vaeloco.paper import ablation as ab
    from vaeloco.paper.walks import quick_dataset

    config = ab.AblationConfig(steps=steps, recipes=recipes)
    cells = ab.CELLS
    if quick:
        data = quick_dataset(out_dir / "data", minutes=0.5)
        cells = (ab.Cell(6, 32, "-"), ab.Cell(6, 64, "F"))
        config = replace(config, steps=200, recipes=("paper",), swings_s=(0.5,),
                         evaluation=EvaluationConfig(warmup_s=1.0, settle_s=0.5, measure_s=2.0))
    elif data is None:
        raise click.UsageError("give --data DIR (made with `vaeloco dataset`), or --quick")
    if cell_names:
        known = {cell.name: cell for cell in cells}
        unknown = sorted(set(cell_names) - set(known))
        if unknown:
            raise click.BadParameter(f"unknown cell(s) {', '.join(unknown)}; the grid: "
                                     f"{', '.join(known)}", param_hint="--cell")
        cells = tuple(known[name] for name in cell_names)
    table = ab.ablation(data, out_dir, config, cells, workers=workers, runs=runs)
    ab.write(table, out_dir)
    click.echo(ab.markdown(table))
    click.echo(f"figure and numbers in {out_dir}")
