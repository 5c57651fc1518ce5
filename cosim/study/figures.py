"""The paper's figure types, drawn with matplotlib from arrays (no file reading here).

Figures 3-5 of the paper: the perception-action loop of one seed; temporal curves with
+-2 SEM bands (seed mean, 6-step moving average); violins per agent; slices of the
observation model; the entropy of A over time; the reservoir space in its principal
plane with the k-means partition.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agent import metrics
from cosim.policy.registry import entry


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
) -> Path:
    """Fig. 3b / 4a / 5b: from bottom to top, true context, context beliefs, observed level, action posteriors."""
    plt = _pyplot()
    T = len(context)
    n_actions = len(action_posteriors)
    heights = [1.2] * n_actions + [1.0, 1.4, 0.8]
    fig, axes = plt.subplots(
        len(heights), 1, figsize=(11, 1.3 * sum(heights)), sharex=True, gridspec_kw={"height_ratios": heights}
    )
    steps = np.arange(T)
    for ax, (name, posterior) in zip(axes[:n_actions], action_posteriors.items()):
        levels = action_levels[name]
        _probabilities_over_time(ax, posterior, "Blues")
        ax.scatter(steps, actions[name], s=4, color="gold", edgecolors="none", label="chosen")
        ax.set_yticks(range(len(levels)), [f"{v:g}" for v in levels], fontsize=6)
        ax.set_ylabel(f"q({name})", fontsize=8)
    ax = axes[n_actions]
    ax.step(steps, signal_level, where="mid", lw=0.6, color="k")
    ax.set_ylim(0.5, 6.5)
    ax.set_ylabel("o_E", fontsize=8)
    ax = axes[n_actions + 1]
    _probabilities_over_time(ax, context_beliefs, "Purples")
    ax.set_ylabel("q(context slot)", fontsize=8)
    ax = axes[-1]
    ax.step(steps, context, where="mid", lw=1.0, color="tab:purple")
    ax.set_yticks(range(len(context_names)), context_names, fontsize=7)
    ax.set_ylabel("true context", fontsize=8)
    ax.set_xlabel("active interaction")
    if reduction_step is not None:
        for ax in axes:
            ax.axvline(reduction_step, color="crimson", lw=0.8, ls="--")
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
    steps = np.arange(len(context))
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
            ax.set_ylabel("E(U)", fontsize=8)
        else:
            ax.step(steps, context, where="mid", lw=1.0, color="tab:purple")
            ax.set_yticks(range(len(context_names)), context_names, fontsize=7)
            ax.set_ylabel("true context", fontsize=8)
    axes[-1, 0].set_xlabel("active interaction")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _probabilities_over_time(ax, probabilities: np.ndarray, cmap: str) -> None:
    """A belief (T, states) as an image: one column per step, one row per state, 0..1."""
    T, n_states = probabilities.shape
    ax.imshow(
        probabilities.T,
        aspect="auto",
        origin="lower",
        cmap=cmap,
        vmin=0,
        vmax=1,
        extent=(-0.5, T - 0.5, -0.5, n_states - 0.5),
        interpolation="nearest",
    )


def temporal(path: Path, curves: dict[str, np.ndarray], ylabel: str, title: str = "") -> Path:
    """Seed mean +- 2 SEM, both smoothed over 6 steps, one line per agent; ``curves[agent]`` is (seeds, T)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.4))
    top = 0.0
    for agent, values in curves.items():
        mean, sem = metrics.temporal(values)
        steps = np.arange(len(mean))
        colour = entry(agent).colour
        ax.plot(steps, mean, lw=1.0, color=colour, label=entry(agent).label)
        ax.fill_between(steps, mean - 2 * sem, mean + 2 * sem, color=colour, alpha=0.2, lw=0)
        top = max(top, float(np.nanmax((mean + 2 * sem)[min(10, len(mean) - 1) :])))
    if top > 0:  # the first steps (D's arbitrary slot, not yet aligned) may lie off the scale
        ax.set_ylim(top=1.1 * top)
    ax.set_xlabel("active interaction")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path)


def violins(path: Path, per_seed: dict[str, np.ndarray], ylabel: str, title: str = "") -> Path:
    """Distribution over seeds of a time-averaged score, one violin per agent."""
    plt = _pyplot()
    agents = list(per_seed)
    fig, ax = plt.subplots(figsize=(1.3 * len(agents) + 1.5, 3.4))
    parts = ax.violinplot([per_seed[a] for a in agents], showmeans=True, showextrema=True)
    for body, agent in zip(parts["bodies"], agents):
        body.set_facecolor(entry(agent).colour)
        body.set_alpha(0.5)
    ax.set_xticks(range(1, len(agents) + 1), [entry(a).label for a in agents], fontsize=7, rotation=15)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


def observation_model(path: Path, slices: dict[str, np.ndarray], xlabel: str, ylabel: str, title: str = "") -> Path:
    """Heatmaps of A slices side by side (e.g. before / after learning); each slice (outcomes, states)."""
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
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        fig.colorbar(image, ax=ax, shrink=0.9)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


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
