"""The paper's figure types, drawn with matplotlib from arrays (no file reading here).

Figures 3-5 of the paper: the perception-action loop of one seed; temporal curves with
+-2 SEM bands (seed mean, 6-step moving average, Supplementary B), cut to the values the
metric can take; violins per agent (a strip of the seeds' points below
``VIOLIN_MIN_SEEDS``); slices of the observation model; the entropy of A over time; the
reservoir space in its principal plane with the k-means partition.

Time axes are active interactions by default; a ``TimeAxis`` puts them in simulation
time (s) instead (``cogmech report --time``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agent import metrics
from cosim.policy.registry import entry

SMOOTHING_STEPS = 6  # the moving average of the temporal curves (Supplementary B)
VIOLIN_MIN_SEEDS = 5  # below this a violin's kernel density says nothing: the seeds are drawn as points


@dataclass(frozen=True)
class TimeAxis:
    """Where the active interactions lie on a time axis: ``first_end`` (s), the simulation time at the
    end of the first active window, and ``window`` (s), a window's length. None of it: interaction indices."""

    first_end: float
    window: float

    def of(self, steps: np.ndarray) -> np.ndarray:
        return self.first_end + self.window * np.asarray(steps, dtype=float)


def _x(count: int, time_axis: TimeAxis | None) -> tuple[np.ndarray, str]:
    """The x values of ``count`` active interactions and the axis's label."""
    steps = np.arange(count)
    if time_axis is None:
        return steps, "active interaction"
    return time_axis.of(steps), "simulation time (s)"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    _pyplot().close(fig)
    return path


def perception_action(
    path: Path,
    context: np.ndarray,
    context_names: list[str],
    context_beliefs: np.ndarray,
    signal_level: np.ndarray,
    action_posteriors: dict[str, np.ndarray],
    actions: dict[str, np.ndarray],
    action_levels: dict[str, list[float]],
    title: str = "",
    reduction_step: int | None = None,
    time_axis: TimeAxis | None = None,
    signal_levels: int = 6,
) -> Path:
    """Fig. 3b / 4a / 5b: from bottom to top, true context, context beliefs, observed level, action posteriors.

    Every belief has its colour bar (probability, 0..1); the chosen actions are in a legend;
    the context slots are the integers 0..K-1; ``reduction_step`` is an active interaction.
    """
    plt = _pyplot()
    T = len(context)
    n_actions = len(action_posteriors)
    heights = [1.2] * n_actions + [1.0, 1.4, 0.8]
    fig, axes = plt.subplots(
        len(heights), 1, figsize=(11, 1.3 * sum(heights)), sharex=True, gridspec_kw={"height_ratios": heights}
    )
    x, xlabel = _x(T, time_axis)
    for ax, (name, posterior) in zip(axes[:n_actions], action_posteriors.items()):
        levels = action_levels[name]
        _probabilities_over_time(fig, ax, x, posterior, "Blues")
        ax.scatter(x, actions[name], s=4, color="gold", edgecolors="none", label="chosen action")
        ax.set_yticks(range(len(levels)), [f"{v:g}" for v in levels], fontsize=6)
        ax.set_ylabel(f"q({name})", fontsize=8)
        ax.legend(fontsize=6, loc="lower right", bbox_to_anchor=(1.0, 1.0), markerscale=3, frameon=False)
    ax = axes[n_actions]
    ax.step(x, signal_level, where="mid", lw=0.6, color="k")
    ax.set_ylim(0.5, signal_levels + 0.5)
    ax.set_yticks(range(1, signal_levels + 1))
    ax.set_ylabel("o_E", fontsize=8)
    ax = axes[n_actions + 1]
    _probabilities_over_time(fig, ax, x, context_beliefs, "Purples")
    ax.set_yticks(range(context_beliefs.shape[1]))  # the slots are states 0..K-1, not the image's edges
    ax.set_ylabel("q(context slot)", fontsize=8)
    ax = axes[-1]
    ax.step(x, context, where="mid", lw=1.0, color="tab:purple")
    ax.set_yticks(range(len(context_names)), context_names, fontsize=7)
    ax.set_ylabel("true context", fontsize=8)
    ax.set_xlabel(xlabel)
    if reduction_step is not None:
        for ax in axes:
            ax.axvline(x[min(reduction_step, T - 1)], color="crimson", lw=0.8, ls="--")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def run_trace(
    path: Path,
    context: np.ndarray,
    context_names: list[str],
    actions: dict[str, np.ndarray],
    action_levels: dict[str, list],
    sensor_means: dict[str, np.ndarray] | None = None,
    signal_energy: np.ndarray | None = None,
    title: str = "",
    energy_label: str = "E(U)",
    time_axis: TimeAxis | None = None,
) -> Path:
    """Any run, whatever its policy logs: from bottom to top, the true context, E(U), the sensors, the actions.

    ``sensor_means[name]`` is each window's mean ``(T,)`` (runs that keep their windows);
    ``signal_energy`` the window's E(U) ``(T,)``, drawn on a log scale. Either may be None.
    """
    plt = _pyplot()
    rows: list[tuple[str, str]] = [("action", name) for name in actions]
    rows += [("sensors", "")] if sensor_means else []
    rows += [("energy", "")] if signal_energy is not None else []
    rows += [("context", "")]
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 1.4 * len(rows) + 0.6), sharex=True, squeeze=False)
    steps, xlabel = _x(len(context), time_axis)
    for ax, (kind, name) in zip(axes[:, 0], rows):
        if kind == "action":
            levels = action_levels[name]
            ax.step(steps, actions[name], where="mid", lw=0.8, color="tab:blue")
            ax.set_yticks(range(len(levels)), [f"{v:g}" if not isinstance(v, str) else v for v in levels], fontsize=6)
            ax.set_ylim(-0.5, len(levels) - 0.5)
            ax.set_ylabel(name, fontsize=8)
        elif kind == "sensors":
            for sensor, values in sensor_means.items():  # type: ignore[union-attr]
                ax.plot(steps, values, lw=0.7, label=sensor)
            ax.set_ylabel("window mean", fontsize=8)
            ax.legend(fontsize=6, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside, not over
        elif kind == "energy":
            ax.semilogy(steps, signal_energy, lw=0.7, color="k")
            ax.set_ylabel(energy_label, fontsize=8)
        else:
            ax.step(steps, context, where="mid", lw=1.0, color="tab:purple")
            ax.set_yticks(range(len(context_names)), context_names, fontsize=7)
            ax.set_ylabel("true context", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _probabilities_over_time(fig, ax, x: np.ndarray, probabilities: np.ndarray, cmap: str) -> None:
    """A belief (T, states) as an image with its colour bar: one column per step at ``x``, one row per state, 0..1."""
    T, n_states = probabilities.shape
    half = 0.5 * (x[1] - x[0]) if T > 1 else 0.5
    image = ax.imshow(
        probabilities.T,
        aspect="auto",
        origin="lower",
        cmap=cmap,
        vmin=0,
        vmax=1,
        extent=(x[0] - half, x[-1] + half, -0.5, n_states - 0.5),
        interpolation="nearest",
    )
    # beside the panel, outside it: the panels keep one width, so their time axes line up
    bar = fig.colorbar(image, cax=ax.inset_axes((1.005, 0.0, 0.012, 1.0)))
    bar.set_label("probability", fontsize=6)
    bar.ax.tick_params(labelsize=6)


def band(values: np.ndarray, bounds: tuple[float, float] = (-np.inf, np.inf)):
    """The seed mean and its +-2 SEM band over time, smoothed over ``SMOOTHING_STEPS``, the band cut to
    ``bounds`` (what the metric can take: a level is 1..N_g, an energy is >= 0). ``values`` is (seeds, T)."""
    mean, sem = metrics.temporal(values, window=SMOOTHING_STEPS)
    return mean, np.clip(mean - 2 * sem, *bounds), np.clip(mean + 2 * sem, *bounds)


def temporal(
    path: Path,
    curves: dict[str, np.ndarray],
    ylabel: str,
    title: str = "",
    bounds: tuple[float, float] = (-np.inf, np.inf),
    time_axis: TimeAxis | None = None,
) -> Path:
    """Seed mean +- 2 SEM (``band``), one line per agent; ``curves[agent]`` is (seeds, T); n in the legend."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.4))
    top = 0.0
    for agent, values in curves.items():
        mean, low, high = band(values, bounds)
        x, xlabel = _x(len(mean), time_axis)
        colour = entry(agent).colour
        ax.plot(x, mean, lw=1.0, color=colour, label=f"{entry(agent).label} (n = {len(values)})")
        ax.fill_between(x, low, high, color=colour, alpha=0.2, lw=0)
        top = max(top, float(np.nanmax(high[min(10, len(mean) - 1) :])))
    if top > 0:  # the first steps (D's arbitrary slot, not yet aligned) may lie off the scale
        ax.set_ylim(top=min(1.1 * top, bounds[1]) if np.isfinite(bounds[1]) else 1.1 * top)
    if np.isfinite(bounds[0]):  # no room below what the metric can take
        ax.set_ylim(bottom=bounds[0] - 0.03 * (ax.get_ylim()[1] - bounds[0]))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}\n(seed mean +- 2 SEM, {SMOOTHING_STEPS}-step moving average)", fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path)


def violins(path: Path, per_seed: dict[str, np.ndarray], ylabel: str, title: str = "") -> Path:
    """Distribution over seeds of a time-averaged score, one violin per agent; with fewer than
    ``VIOLIN_MIN_SEEDS`` seeds, each seed's point and the mean instead (a strip plot)."""
    plt = _pyplot()
    agents = list(per_seed)
    fig, ax = plt.subplots(figsize=(1.3 * len(agents) + 1.5, 3.4))
    if min(len(per_seed[a]) for a in agents) >= VIOLIN_MIN_SEEDS:
        parts = ax.violinplot([per_seed[a] for a in agents], showmeans=True, showextrema=True)
        for body, agent in zip(parts["bodies"], agents):
            body.set_facecolor(entry(agent).colour)
            body.set_alpha(0.5)
    else:
        for i, agent in enumerate(agents, start=1):
            values = np.asarray(per_seed[agent], dtype=float)
            spread = np.linspace(-0.08, 0.08, len(values)) if len(values) > 1 else np.zeros(1)
            ax.scatter(
                i + spread, values, s=18, color=entry(agent).colour, zorder=3, label="a seed" if i == 1 else None
            )
            ax.hlines(values.mean(), i - 0.2, i + 0.2, color="k", lw=1.0, label="mean" if i == 1 else None)
        ax.legend(fontsize=6, frameon=False)
        ax.set_xlim(0.5, len(agents) + 0.5)
    ax.set_xticks(
        range(1, len(agents) + 1),
        [f"{entry(a).label}\nn = {len(per_seed[a])}" for a in agents],
        fontsize=7,
        rotation=15,
    )
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


def observation_model(
    path: Path,
    slices: dict[str, np.ndarray],
    xlabel: str,
    ylabel: str,
    title: str = "",
    x_values: list | None = None,
    y_values: list | None = None,
) -> Path:
    """Heatmaps of A slices side by side (e.g. before / after learning); each slice (outcomes, states).

    ``x_values`` and ``y_values`` label the columns and rows (the action's level values, as
    the perception-action figure shows them; the o_E levels 1..N_g); without, their indices.
    """
    plt = _pyplot()
    # constrained layout gives each colour bar its own room, beside its panel and clear of the next one
    fig, axes = plt.subplots(1, len(slices), figsize=(3.4 * len(slices), 3.0), squeeze=False, layout="constrained")
    for ax, (name, matrix) in zip(axes[0], slices.items()):
        image = ax.imshow(
            np.ma.masked_invalid(matrix),
            origin="lower",
            aspect="auto",
            cmap="viridis",
            vmin=0,
            vmax=max(float(np.nanmax(matrix)), 1e-9),
        )
        ax.set_title(name, fontsize=8)
        if x_values is not None:
            ax.set_xticks(range(len(x_values)), [_text(v) for v in x_values], fontsize=6, rotation=90)
        if y_values is not None:
            ax.set_yticks(range(len(y_values)), [_text(v) for v in y_values], fontsize=7)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        fig.colorbar(image, ax=ax, shrink=0.9)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _text(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def reservoir_space(
    path: Path,
    points: np.ndarray,
    context: np.ndarray,
    context_names: list[str],
    centroids: np.ndarray,
    title: str = "",
) -> Path:
    """Fig. 5c: reservoir features in their principal plane ``points`` ``(T, 2)`` coloured by true
    context, the k-means partition around the ``centroids`` ``(K, 2)`` in that plane shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.05 * (hi - lo)
    gx, gy = np.meshgrid(
        np.linspace(lo[0] - pad[0], hi[0] + pad[0], 300), np.linspace(lo[1] - pad[1], hi[1] + pad[1], 300)
    )
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    # the partition as seen in the plane: nearest projected centroid
    nearest = np.argmin(((grid[:, None, :] - centroids[None]) ** 2).sum(-1), axis=1).reshape(gx.shape)
    ax.contourf(gx, gy, nearest, levels=np.arange(len(centroids) + 1) - 0.5, cmap="Pastel2", alpha=0.6)
    for c, name in enumerate(context_names):
        mask = context == c
        ax.scatter(points[mask, 0], points[mask, 1], s=5, label=name)
    ax.scatter(centroids[:, 0], centroids[:, 1], marker="x", s=60, color="k", label="centroids")
    ax.set_xlabel("PC 1")
    ax.set_ylabel("PC 2")
    ax.legend(fontsize=7, frameon=False)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)
