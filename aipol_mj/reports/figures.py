"""The figures of the paper's experiments (Figs. 1-4) and the CSV tables behind them.

Figures are drawn on ``matplotlib.figure.Figure`` objects (no pyplot state, no display needed)
from the rows that `aipol_mj.experiments.table` returns, so a CSV read back gives the same
figure.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

#: The bicycles of Fig. 2, named as results.md names them.
BICYCLE_NAMES = {"mujoco": "MuJoCo bicycle", "reference": "paper's bicycle"}
# Paper's Fig. 3 colours: red forward, blue backward, green neutral.
ACTION_COLOURS = {"backward": "tab:blue", "neutral": "tab:green", "forward": "tab:red"}
METHOD_STYLES = {
    "model_based": dict(color="tab:blue", linestyle="-", label="AIPoL, known model (pi_U)"),
    "model_free": dict(color="tab:cyan", linestyle="-.", label="AIPoL, model-free (pi_Q)"),
    "sarsa": dict(color="tab:red", linestyle="--", label="SARSA(lambda)"),
}


def csv_value(value: Any) -> Any:
    """A float to 10 significant digits (5.35, not 5.3500000000000005); others as they are."""
    if isinstance(value, float) and math.isfinite(value):
        return f"{value:.10g}"
    return value


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Writes ``rows`` (dicts) as a CSV with the union of their keys as the header."""
    path = Path(path)
    fields: list[str] = []
    for row in rows:
        fields.extend(key for key in row if key not in fields)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows({k: csv_value(v) for k, v in row.items()} for row in rows)
    return path


def _save(figure: Figure, path: str | Path) -> Path:
    path = Path(path)
    figure.savefig(path, dpi=120, bbox_inches="tight")
    return path


def _no_data(path: str | Path, title: str) -> Path:
    figure = Figure(layout="constrained", figsize=(5, 3))
    axes = figure.add_subplot()
    axes.text(0.5, 0.5, "no finished runs", ha="center", va="center", transform=axes.transAxes)
    axes.set_axis_off()
    axes.set_title(title)
    return _save(figure, path)


#: The mountain car's episode: a run that misses the goal counts this many steps.
STEP_CAP = 1_000


def friction_figure(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Fig. 1: steps per episode (mean and standard deviation over runs) against friction.

    A run that misses the goal counts the episode's 1,000 steps, so no run lies above the cap:
    the bars and bands (one standard deviation) are clipped to [0, 1,000].
    """
    title = "Mountain car: steps to the goal vs friction"
    rows = [r for r in rows if r["steps_mean"] is not None]
    if not rows:
        return _no_data(path, title)
    figure = Figure(layout="constrained", figsize=(6.5, 4.5))
    axes = figure.add_subplot()
    runs = 0
    for method, style in METHOD_STYLES.items():
        mine = sorted((r for r in rows if r["method"] == method), key=lambda r: r["friction"])
        if not mine:
            continue
        x = np.array([r["friction"] for r in mine])
        mean = np.array([r["steps_mean"] for r in mine])
        std = np.array([r["steps_std"] for r in mine])
        low, high = np.clip(mean - std, 0, STEP_CAP), np.clip(mean + std, 0, STEP_CAP)
        runs = max(runs, max(r["runs"] for r in mine))
        axes.errorbar(
            x, mean, yerr=np.maximum((mean - low, high - mean), 0), capsize=3, marker="o",
            markersize=4, **style,
        )
        axes.fill_between(x, low, high, color=style["color"], alpha=0.1)
    axes.axhline(STEP_CAP, color="grey", linewidth=0.8, linestyle=":")
    axes.text(
        axes.get_xlim()[0], STEP_CAP, " cap: goal not reached", va="bottom", fontsize=8,
        color="grey",
    )
    axes.set_ylim(0, STEP_CAP * 1.08)
    axes.set_xlabel("friction (fraction of speed lost per control step)")
    axes.set_ylabel(f"steps per episode ({STEP_CAP:,} = goal not reached)")
    axes.set_title(
        f"{title}\npoints: mean of {runs} run{'s' if runs != 1 else ''}; bars and bands: "
        f"± 1 standard deviation, clipped to [0, {STEP_CAP:,}]",
        fontsize=10,
    )
    axes.legend(fontsize=8)
    axes.grid(alpha=0.3)
    return _save(figure, path)


def _heat_map(axes, values, x_labels, y_labels, x_name, y_name, colour_map, limits, text_format):
    """An annotated heat map of ``values`` (rows: y labels); NaN cells read '-'."""
    image = axes.imshow(
        values, origin="lower", cmap=colour_map, vmin=limits[0], vmax=limits[1], aspect="auto"
    )
    axes.set_xticks(range(len(x_labels)), x_labels)
    axes.set_yticks(range(len(y_labels)), y_labels)
    axes.set_xlabel(x_name)
    axes.set_ylabel(y_name)
    for (i, j), value in np.ndenumerate(values):
        if not np.isfinite(value):
            axes.text(j, i, "-", ha="center", va="center", fontsize=8)
            continue
        red, green, blue, _ = image.cmap(image.norm(value))
        dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
        axes.text(
            j,
            i,
            text_format.format(value),
            ha="center",
            va="center",
            fontsize=8,
            color="white" if dark else "black",
        )
    return image


def bicycle_figure(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Fig. 2: the fraction of runs that balance, against the number and length of CDs."""
    title = "Bicycle: fraction of runs balancing"
    rows = [r for r in rows if r["success_fraction"] is not None]
    if not rows:
        return _no_data(path, title)
    def panel(r):
        return r.get("model", "mujoco"), r.get("recipe", "paper"), r["cd_start"]

    panels = sorted({panel(r) for r in rows}, key=lambda p: (p[0], p[1] != "paper", p[2]))
    columns = min(len(panels), 3)
    lines = -(-len(panels) // columns)
    figure = Figure(layout="constrained", figsize=(5.5 * columns, 4.5 * lines))
    for k, (model, recipe, start) in enumerate(panels):
        mine = [r for r in rows if panel(r) == (model, recipe, start)]
        numbers = sorted({r["n_cds"] for r in mine})
        lengths = sorted({r["cd_length"] for r in mine})
        values = np.full((len(numbers), len(lengths)), np.nan)
        for r in mine:
            values[numbers.index(r["n_cds"]), lengths.index(r["cd_length"])] = r["success_fraction"]
        axes = figure.add_subplot(lines, columns, k + 1)
        image = _heat_map(
            axes,
            values,
            lengths,
            numbers,
            "CD length",
            "number of CDs",
            "viridis",
            (0, 1),
            "{:.2f}",
        )
        runs, steps = max(r["runs"] for r in mine), mine[0]["steps"]
        recipe_name = "Table 1" if recipe == "paper" else "defaults"
        axes.set_title(
            f"{BICYCLE_NAMES.get(model, model)}, {recipe_name}: CDs from the {start} start\n"
            f"({runs} run{'s' if runs != 1 else ''}, {steps:,} steps)"
        )
    figure.colorbar(image, ax=figure.axes, label="fraction balancing")
    figure.suptitle(title)
    return _save(figure, path)


def pendulum_figure(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Fig. 4: success rate and mean time to the up-state over C x 1/sigma^2, one row of panels
    per reading of the kernel's units (and CD recipe); the control cells are left out."""
    title = "Pendulum: sensitivity to the RankSVM's C and 1/sigma^2"
    rows = [r for r in rows if r["success_rate"] is not None and not r.get("control", False)]
    if not rows:
        return _no_data(path, title)
    def panel(row: Mapping[str, Any]) -> tuple[str, str]:
        return row.get("cds", "paper"), row.get("units", "scaled")

    panels = sorted({panel(r) for r in rows})
    figure = Figure(layout="constrained", figsize=(12, 4.5 * len(panels)))
    finite = [r["time_first_up_mean"] for r in rows if r["time_first_up_mean"] is not None]
    limits = (0.0, float(max(finite)) if finite else 20.0)
    for k, (cds, units) in enumerate(panels):
        mine = [r for r in rows if panel(r) == (cds, units)]
        Cs = sorted({r["C"] for r in mine})
        gammas = sorted({r["gamma"] for r in mine})
        success = np.full((len(Cs), len(gammas)), np.nan)
        time_up = np.full_like(success, np.nan)
        for r in mine:
            index = Cs.index(r["C"]), gammas.index(r["gamma"])
            success[index] = r["success_rate"]
            if r["time_first_up_mean"] is not None:
                time_up[index] = r["time_first_up_mean"]
        labels_c = [f"{c:g}" for c in Cs]
        labels_g = [f"{g:g}" for g in gammas]
        left = figure.add_subplot(len(panels), 2, 2 * k + 1)
        right = figure.add_subplot(len(panels), 2, 2 * k + 2)
        image = _heat_map(
            left, success, labels_g, labels_c, "1/sigma^2", "C", "viridis", (0, 1), "{:.1f}"
        )
        figure.colorbar(image, ax=left, label="success rate (up, and stayed up)")
        image = _heat_map(
            right, time_up, labels_g, labels_c, "1/sigma^2", "C", "magma_r", limits, "{:.1f}"
        )
        figure.colorbar(image, ax=right, label="mean time first up (s)")
        runs = max(r["runs"] for r in mine)
        reading = f"{units} units, {cds} CDs"
        left.set_title(f"{reading}: success rate ({runs} runs per cell)")
        right.set_title(f"{reading}: time to the up-state (runs that got up)")
    figure.suptitle(title)
    return _save(figure, path)


def maps_figure(result: Mapping[str, Any], path: str | Path, seed: int | None = None) -> Path:
    """Fig. 3: the CD, U, SARSA's value, one AIPoL trajectory and the three policy maps."""
    positions, velocities = np.array(result["positions"]), np.array(result["velocities"])
    extent = (positions[0], positions[-1], velocities[0], velocities[-1])
    figure = Figure(layout="constrained", figsize=(17, 8))
    panels = figure.subplots(2, 4)
    _value_maps(figure, panels[0], result, extent)
    _policy_maps(panels[1], result, extent)
    suffix = "" if seed is None else f" (run seed {seed})"
    figure.suptitle(f"Mountain car: AIPoL and SARSA over the state plane{suffix}")
    return _save(figure, path)


def _state_plane(axes, extent: tuple, title: str) -> None:
    """The mountain car's (position, velocity) plane on ``axes``, titled."""
    axes.set_xlim(extent[0], extent[1])
    axes.set_ylim(extent[2], extent[3])
    axes.set_xlabel("position x (m)")
    axes.set_ylabel("velocity dx/dt (m/s)")
    axes.set_title(title)


def _value_maps(figure: Figure, row, result: Mapping[str, Any], extent: tuple) -> None:
    """Fig. 3's first row: the CD (a), U (b), SARSA's value (c) and a trajectory (d)."""
    cd = np.array(result["cd"])
    row[0].plot(cd[:, 0], cd[:, 1], ".", markersize=2, color="black")
    row[0].plot(cd[0, 0], cd[0, 1], "o", color="tab:orange", label="start (target state)")
    row[0].legend(loc="lower right", fontsize=8)
    _state_plane(row[0], extent, f"(a) counter-demonstration ({len(cd)} states, neutral)")
    # U is a ranking: only its order means something, so it is shown rescaled to [0, 1].
    u = np.array(result["u"], dtype=float)
    span = float(np.ptp(u))
    u = (u - u.min()) / span if span > 0 else np.zeros_like(u)
    for axes, values, title, label in (
        (row[1], u, "(b) pseudo-value U (AIPoL)",
         "U, rescaled to [0, 1]"),
        (row[2], np.array(result["sarsa_value"]), "(c) SARSA's value max_a Q",
         "max_a Q (about -steps to the goal)"),
    ):
        image = axes.imshow(values, origin="lower", extent=extent, aspect="auto", cmap="viridis")
        figure.colorbar(image, ax=axes, label=label)
        _state_plane(axes, extent, title)
    path_xy = np.array(result["trajectory"])
    row[3].plot(path_xy[:, 0], path_xy[:, 1], "-", color="tab:purple", linewidth=1)
    row[3].plot(path_xy[0, 0], path_xy[0, 1], "o", color="tab:orange")
    outcome = "goal" if result["trajectory_goal_reached"] else "no goal"
    _state_plane(row[3], extent,
                 f"(d) AIPoL (pi_Q) trajectory: {len(path_xy) - 1} steps, {outcome}")


def _policy_maps(row, result: Mapping[str, Any], extent: tuple) -> None:
    """Fig. 3's second row: the policies pi_U (e), pi_Q (f), SARSA's (g), and their key."""
    names = result["action_names"]
    colours = ListedColormap([ACTION_COLOURS.get(name, "grey") for name in names])
    for axes, key, title in (
        (row[0], "pi_u", "(e) policy pi_U (known model)"),
        (row[1], "pi_q", "(f) policy pi_Q (model-free)"),
        (row[2], "pi_sarsa", "(g) SARSA's greedy policy"),
    ):
        axes.imshow(
            np.array(result[key]),
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap=colours,
            vmin=-0.5,
            vmax=len(names) - 0.5,
            interpolation="nearest",
        )
        _state_plane(axes, extent, title)
    row[3].set_axis_off()
    row[3].legend(
        handles=[Patch(color=ACTION_COLOURS.get(n, "grey"), label=n) for n in names],
        loc="center",
        title="action",
    )


def format_number(value: Any, digits: int = 3) -> str:
    """A short text for a table cell: '-' for None, ints as ints, floats to ``digits``."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)
