"""``vaeloco paper <name>``: one command per experiment of the paper, ``--quick`` for CI."""

from __future__ import annotations

from pathlib import Path

import click

from vaeloco.shared.model_paths import DEFAULT_MODEL


@click.group()
def paper() -> None:
    """The paper's experiments from our own runs (figures + JSON; see REPRODUCTION.md)."""


@paper.command("receptive-field")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False,
                                                       path_type=Path),
              default=DEFAULT_MODEL, show_default=True, help="VAE checkpoint.")
@click.option("--data", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="Expert dataset (default: a fresh 12 s expert walk).")
@click.option("--quick", is_flag=True, help="A 6 s walk and 128 windows (CI).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("paper/receptive_field"), show_default=True)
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
    result["model"] = str(model_path)
    rf.write(result, out_dir)
    for name, info in result["dims"].items():
        shares = ", ".join(f"{g} {v:.0%}" for g, v in sorted(info["group_share"].items(),
                                                           key=lambda kv: -kv[1]))
        click.echo(f"z[{info['dim']}] ({name}): {shares}; newest quarter of the window "
                   f"{info['window_quarter_share_oldest_to_newest'][-1]:.0%}")
    click.echo(f"figure and numbers in {out_dir}")
