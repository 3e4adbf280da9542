"""Table I (paper §V-C): how small the VAE can be and still walk.

The paper's grid: latent size 6 at widths 64 … 256 and widths 256 at latent sizes 6, 29, 61 and
125 (the original, O), plus two variants of the minimal model: the encoder's window cut from
N = 80 to 60 states (0.3 s at 200 Hz) and its rate halved to 100 Hz (N = 40, stride 4, still
0.4 s). Every cell is trained with the same stated budget (steps, batch, rate, seed, data, BCE
target: ``vaeloco train``'s defaults) and judged in closed loop by ``vaeloco evaluate``'s swing
rows (lockstep, in one process): it *walks* when it walks at the dataset's cadence (0.5 s swing,
no fall, measured swing within 15 %), and its swing range is the unbroken run of walking rows
around it. A cell trained before with exactly that configuration and budget (a milestone of a
``training/`` run) is taken instead of trained again.

Cells run as parallel worker processes (one torch thread each) and resume: training resumes
from its state, and a judged cell's ``cell.json`` is taken as it is.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from vaeloco.evaluate import EvaluationConfig, swing_row, walking_range
from vaeloco.paper.results import write_results
from vaeloco.shared.features import N_STATES, STRIDE_TICKS
from vaeloco.shared.model_paths import path_for_results

PAPER = ("Table I: latent 6 walks at widths 128, 192 and 256, not at 64 or 96; latent 29, 61 "
         "and 125 walk at width 256; N = 60 (0.3 s window) does not learn the gait phase; "
         "f_enc = 100 Hz is not stable in closed loop (§V-C)")
JUDGE_SWINGS_S = (0.5, 0.4, 0.3125, 0.25, 0.15, 0.125)  # the dataset's cadence, then §V-E's


@dataclass(frozen=True)
class Cell:
    """One model of the grid and the paper's verdict on it (T walks, F does not, O original)."""

    latent: int
    width: int
    paper: str
    n_states: int = N_STATES
    stride: int = STRIDE_TICKS

    @property
    def name(self) -> str:
        variant = "" if (self.n_states, self.stride) == (N_STATES, STRIDE_TICKS) else \
            f"_n{self.n_states}_r{self.stride}"
        return f"l{self.latent}_w{self.width}{variant}"


CELLS = (Cell(6, 64, "F"), Cell(6, 96, "F"), Cell(6, 128, "T"), Cell(6, 192, "T"),
         Cell(6, 256, "T"), Cell(29, 256, "T"), Cell(61, 256, "T"), Cell(125, 256, "O"),
         Cell(6, 128, "F", n_states=60), Cell(6, 128, "F", n_states=40, stride=4))


@dataclass(frozen=True)
class AblationConfig:
    steps: int = 20_000  # the stated budget of every cell (ours; the paper's is 1e6, §IV-B)
    recipes: tuple[str, ...] = ("paper", "quadrature")
    swings_s: tuple[float, ...] = JUDGE_SWINGS_S
    evaluation: EvaluationConfig = EvaluationConfig()
    batch: int = 256  # vaeloco train's defaults (§IV-B)
    lr: float = 1e-3
    seed: int = 0
    robot: str = "anymal_b"


def train_config(cell: Cell, config: AblationConfig):  # -> TrainConfig
    from vaeloco.shared.vae import VaeConfig
    from vaeloco.train import TrainConfig

    model = VaeConfig(latent=cell.latent, width=cell.width, n_states=cell.n_states,
                      stride=cell.stride)
    every = min(config.steps, 5000)
    return TrainConfig(model=model, steps=config.steps, batch=config.batch, lr=config.lr,
                       seed=config.seed, eval_every=min(every, 1000), checkpoint_every=every,
                       milestones=())


def known_checkpoint(cell: Cell, config: AblationConfig, runs: Path) -> Path | None:
    """A milestone of a ``training/`` run trained exactly as the cell would be, at the budget."""
    folder = runs / f"{config.robot}_l{cell.latent}_w{cell.width}" / "milestones" / \
        f"step_{config.steps:07d}"
    card_path = folder / "card.json"
    if not card_path.exists():
        return None
    card = json.loads(card_path.read_text())
    wanted = train_config(cell, config)
    same = (card.get("steps") == config.steps and card.get("seed") == config.seed
            and card.get("batch") == config.batch and card.get("lr") == config.lr
            and card["data"].get("contact_target") == wanted.contact_target
            and all(card["config"].get(k) == v for k, v in wanted.model.to_dict().items()))
    return folder / "model.pt" if same else None


def judge(model_path: Path, config: AblationConfig) -> dict[str, Any]:
    """Per recipe: the swing rows, whether it walks at the dataset's cadence, its range."""
    verdicts = {}
    for recipe in config.recipes:
        evaluation = replace(config.evaluation, robot=config.robot, recipe=recipe)
        rows = [swing_row(model_path, evaluation, swing_s) for swing_s in config.swings_s]
        swing_range = walking_range(rows)
        verdicts[recipe] = {"walks": swing_range is not None, "swing_range_s": swing_range,
                            "rows": rows}
    return verdicts


def run_cell(cell: Cell, config: AblationConfig, data: Path, out_dir: Path,
             runs: Path) -> dict[str, Any]:
    """Train (or take, or resume) and judge one cell; its result is kept in ``cell.json``."""
    from vaeloco.shared.blas import set_blas_threads
    from vaeloco.shared.vae_model import load_model
    from vaeloco.train import train

    set_blas_threads(1)
    cell_dir = out_dir / cell.name
    result_path = cell_dir / "cell.json"
    if result_path.exists():
        kept = json.loads(result_path.read_text())
        if kept.get("ablation") == _config_dict(config):
            return kept
    model_path = known_checkpoint(cell, config, runs)
    source = "training run milestone" if model_path is not None else "trained here"
    if model_path is None:
        model_path = train(data, cell_dir / "model", train_config(cell, config),
                           name=f"ablation_{cell.name}", progress=False)
    card = load_model(model_path).card
    result = {"cell": asdict(cell), "name": cell.name, "model": path_for_results(model_path),
              "source": source, "steps": card.get("steps"), "wall_s": card.get("wall_s"),
              "val_total": card.get("val", {}).get("val_total"),
              "val_contact_accuracy": card.get("val", {}).get("val_contact_accuracy"),
              "judged": judge(model_path, config), "ablation": _config_dict(config)}
    cell_dir.mkdir(parents=True, exist_ok=True)
    result_path.write_text(json.dumps(result, indent=1, default=float) + "\n")
    return result


def _config_dict(config: AblationConfig) -> dict[str, Any]:
    return json.loads(json.dumps(asdict(config), default=float))


def _run_cell_job(job: tuple[Cell, AblationConfig, Path, Path, Path]) -> dict[str, Any]:
    return run_cell(*job)


def ablation(data: Path, out_dir: Path, config: AblationConfig = AblationConfig(),
             cells: tuple[Cell, ...] = CELLS, workers: int = 1, runs: Path = Path("training"),
             progress: bool = True) -> dict[str, Any]:
    """Every cell (module docstring), ``workers`` at a time; the table as a dict."""
    from tqdm import tqdm

    jobs = [(cell, config, Path(data), Path(out_dir), Path(runs)) for cell in cells]
    bar = tqdm(total=len(jobs), desc="ablation cells", unit="cell", disable=not progress)
    results = []
    if workers == 1:
        for job in jobs:
            results.append(_run_cell_job(job))
            bar.update(1)
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            for result in pool.imap_unordered(_run_cell_job, jobs):
                results.append(result)
                bar.update(1)
    bar.close()
    order = [cell.name for cell in cells]
    results.sort(key=lambda r: order.index(r["name"]))
    return {"paper": PAPER, "config": _config_dict(config), "data": path_for_results(data),
            "cells": results}


def verdict(result: dict[str, Any], recipe: str) -> str:
    """'T' (walks; with its swing range) or 'F' for one cell and recipe."""
    judged = result["judged"][recipe]
    if not judged["walks"]:
        return "F"
    low, high = judged["swing_range_s"]
    if low == high:
        return f"T ({1e3 * low:.0f} ms only)"
    return f"T ({1e3 * low:.0f}–{1e3 * high:.0f} ms)"


def markdown(table: dict[str, Any]) -> str:
    recipes = table["config"]["recipes"]
    head = ["cell", "paper", *[f"ours, {r} recipe" for r in recipes], "steps", "steps/s",
            "held-out loss", "contact accuracy", "model"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table["cells"]:
        c = r["cell"]
        label = f"{c['latent']} × {c['width']}"
        if (c["n_states"], c["stride"]) != (N_STATES, STRIDE_TICKS):
            label += f", N {c['n_states']}, {400 // c['stride']} Hz"
        loss = r["val_total"]
        accuracy = r["val_contact_accuracy"]
        rate = r["steps"] / r["wall_s"] if r.get("wall_s") else None
        lines.append("| " + " | ".join([
            label, c["paper"], *[verdict(r, recipe) for recipe in recipes], str(r["steps"]),
            f"{rate:.0f}" if rate else "–",
            f"{loss:.2f}" if loss is not None else "–",
            f"{accuracy:.3f}" if accuracy is not None else "–", r["source"]]) + " |")
    return "\n".join(lines) + "\n"


def plot(table: dict[str, Any], path: Path) -> None:
    """Per recipe: each cell's walking swing range as a bar, the paper's verdict beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recipes = table["config"]["recipes"]
    cells = table["cells"]
    fig, axes = plt.subplots(1, len(recipes), figsize=(5.5 * len(recipes), 0.45 * len(cells) + 1.5),
                             squeeze=False, sharey=True)
    swings = table["config"]["swings_s"]
    for ax, recipe in zip(axes[0], recipes, strict=True):
        for y, r in enumerate(cells):
            for row in r["judged"][recipe]["rows"]:
                ax.plot(row["swing_s"], y, "o" if row["walks"] else "x",
                        color="tab:green" if row["walks"] else "tab:red", ms=6)
            span = r["judged"][recipe]["swing_range_s"]
            if span is not None:
                ax.plot(span, [y, y], color="tab:green", lw=4, alpha=0.4)
        ax.set_xlim(max(swings) + 0.05, min(swings) - 0.05)  # faster to the right
        ax.set_xlabel("commanded swing [s]")
        ax.set_title(f"{recipe} recipe, {table['config']['steps']} steps")
        ax.grid(axis="x", color="0.9")
    axes[0][0].set_yticks(np.arange(len(cells)),
                          [f"{r['name']} (paper {r['cell']['paper']})" for r in cells])
    axes[0][0].invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(table: dict[str, Any], out_dir: Path) -> Path:
    """ablation.png, ablation.json and ablation.md in ``out_dir``."""
    write_results(out_dir, "ablation", table, plot)
    (out_dir / "ablation.md").write_text(markdown(table))
    return out_dir
