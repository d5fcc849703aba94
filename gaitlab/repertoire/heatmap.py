"""``gaitlab report`` of a map: the map as a heat map, and a Markdown summary.

- ``map.png``: each cell of the grid coloured by its elite's fitness (the mean over the map's
  worlds), empty cells blank; the first descriptor across, the second up (forward and turning
  speed; duty factor and stride, each cell the best press);
- ``report.md``: the plugins, the grid, the coverage, the best elite and the evaluations.
"""

from __future__ import annotations

from pathlib import Path
import numpy as np

from gaitlab.repertoire.load import Repertoire, load


def fitness_grid(repertoire: Repertoire) -> np.ndarray:
    """``grid[i, j]``: the fitness of the elite in cell (i, j); NaN where no elite is."""
    grid = np.full(repertoire.grid, np.nan)
    for cell, value in zip(repertoire.cells, repertoire.fitness):
        grid[tuple(cell)] = value
    return grid


def drawn_grid(repertoire: Repertoire) -> np.ndarray:
    """The grid over the first two descriptors, each cell the best elite along the others (NaN
    where none is)."""
    grid = fitness_grid(repertoire)
    if grid.ndim <= 2:
        return grid
    others = tuple(range(2, grid.ndim))
    filled = ~np.isnan(grid)
    best: np.ndarray = np.where(filled.any(axis=others), np.max(np.where(filled, grid, -np.inf), axis=others), np.nan)
    return best


def map_figure(repertoire: Repertoire, path: Path) -> Path:
    """The heat map of the map's fitness over its first two descriptors (with more, each cell
    shows the best elite along the others)."""
    from gaitlab.figures import pyplot, save

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    (x_low, x_high), (y_low, y_high) = repertoire.ranges[:2]
    image = ax.imshow(drawn_grid(repertoire).T, origin="lower", aspect="auto", cmap="viridis",
                      extent=(x_low, x_high, y_low, y_high), interpolation="nearest")
    fig.colorbar(image, ax=ax, label=f"fitness ({repertoire.fitness_name}), mean of {_worlds(repertoire.worlds.shape[1])}")
    ax.set_xlabel(_label(repertoire.descriptor_names[0]))
    ax.set_ylabel(_label(repertoire.descriptor_names[1]))
    ax.set_title(f"{repertoire.gait} on {repertoire.robot}: {len(repertoire)} elites, {repertoire.evaluations} evaluations")
    return save(fig, path)


def _worlds(count: int) -> str:
    return "1 world" if count == 1 else f"{count} worlds"


def _label(name: str) -> str:
    return {"speed_m_s": "forward speed (m/s)", "turn_m_s": "turning speed (m/s)", "duty": "duty factor (share down)",
            "stride": "stride (share of the leg's span)", "press": "press (share of femur + tibia)"}.get(name, name)


def map_markdown(repertoire: Repertoire, figure: Path) -> str:
    """The report's text: what was mapped, how full the map is, its best elite."""
    cells = int(np.prod(repertoire.grid))
    best = int(np.argmax(repertoire.fitness))
    state = "finished" if repertoire.finished else "cut off (`gaitlab resume` finishes it)"
    lines = [f"# Map of {repertoire.gait} on {repertoire.robot}", "",
             f"![map]({figure.name})", "",
             f"- record: `{repertoire.path}` ({state})",
             f"- evaluations: {repertoire.evaluations}, each in {_worlds(repertoire.worlds.shape[1])}",
             f"- grid: {' x '.join(map(str, repertoire.grid))} cells over "
             + ", ".join(f"{n} [{lo:g}, {hi:g}]" for n, (lo, hi) in zip(repertoire.descriptor_names, repertoire.ranges)),
             f"- elites: {len(repertoire)} of {cells} cells ({100 * len(repertoire) / cells:.0f}%)",
             f"- best elite: fitness {repertoire.fitness[best]:.4g} at "
             + ", ".join(f"{n} {v:.4g}" for n, v in zip(repertoire.descriptor_names, repertoire.descriptors[best])),
             f"- mean elite fitness: {float(np.mean(repertoire.fitness)):.4g}", ""]
    return "\n".join(lines)


def map_report(path: Path, out: Path) -> Path:
    """``map.png`` and ``report.md`` of the map in ``path``; returns the Markdown file."""
    repertoire = load(path)
    figure = map_figure(repertoire, out / "map.png")
    markdown = out / "report.md"
    markdown.write_text(map_markdown(repertoire, figure))
    return markdown

