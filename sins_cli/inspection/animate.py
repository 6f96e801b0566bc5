"""Animate one system's run on one world (sections 2.2, 2.4 and 3.1): ``sins world replay``.

The world is regenerated from its seed (or loaded from a file) as ``sins world show`` does
(``sins_cli.inspection.worlds``); a world of a recorded run is replayed as the run played it
(``worlds.replay_run``: its settings, seeds and the case library its earlier worlds built), any other
world is run alone. The system runs on it with its trace on
(``sins_cli.model.simulate.TRACE_COLUMNS``), and the animation shows, frame by frame: the
robot's path growing, coloured by the SINS case in use; the obstacles within the sphere of
influence (safety margin + sphere of influence beyond their surface, D1) highlighted; the
four schema parameters as traces growing beside the map; and, for SINS, the case in use
and its match position. Frames are subsampled evenly over the steps (``--frames``), so a
1000-step world stays a few MB. Writers: ``.gif`` (Pillow), ``.mp4`` (ffmpeg, when
installed) and ``.html`` (matplotlib's JavaScript player, frames embedded: works offline).
"""

from __future__ import annotations

import html
import re
import shutil
from pathlib import Path

import numpy as np

from sins_cli.config import ConfigError
from sins_cli.config import compose_config
from sins_cli.inspection.worlds import (alone_note, check_experiment, check_system, chosen_world, describe,
                                        recorded_task, replay, replay_run, run_lines)
from sins_cli.model.files import atomic_write_bytes
from sins_cli.model.kinds import kind_of
from sins_cli.model.names import PARAM_NAMES
from sins_cli.model.simulate import TRACE_COLUMNS

ANIMATION_SUFFIXES = (".gif", ".mp4", ".html")
FPS = 12
DPI = 80
NO_CASE = "0.55"        # the path before SINS's first retrieval, or of a system without cases
SENSED = "#ffd966"      # an obstacle within the sphere of influence (not a tab20 colour: cases use those)
SENSED_EDGE = "#a06f00"
OBSTACLE = "0.75"
COL = {name: i for i, name in enumerate(TRACE_COLUMNS)}


def ffmpeg_available() -> bool:
    """matplotlib's FFMpegWriter finds its binary (``animation.ffmpeg_path``) on the PATH."""
    import matplotlib

    return shutil.which(str(matplotlib.rcParams["animation.ffmpeg_path"])) is not None


def check_animation_path(out: Path, option: str) -> None:
    """An animation the user asked for: a .gif, .mp4 (with ffmpeg) or .html file name, not a directory."""
    suffix = out.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise ConfigError(f"{option}: {str(out)!r} must end in .gif, .mp4 or .html")
    if out.is_dir():
        raise ConfigError(f"{option}: {str(out)!r} is a directory")
    if suffix == ".mp4" and not ffmpeg_available():
        raise ConfigError(f"{option}: ffmpeg is not installed; use .gif or .html")


def frame_steps(steps: int, frames: int) -> np.ndarray:
    """At most ``frames`` step indices spread evenly over 0..steps, the last step always included."""
    return np.unique(np.linspace(0, steps, min(frames, steps + 1)).round().astype(int))


def sensed_obstacles(world, x: float, y: float, reach: float) -> np.ndarray:
    """Which obstacles have their surface within ``reach`` [u] of (x, y)."""
    return np.hypot(world.obs_x - x, world.obs_y - y) - world.obs_r <= reach


def case_colours(cases: np.ndarray) -> list:
    """One colour per step: its case's in the tab20 cycle, grey where no case is in use."""
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    return [NO_CASE if c < 0 else cmap(int(c) % 20) for c in cases]


# the HTML player's Font Awesome icons (a stylesheet from a CDN) as plain characters
ICONS = {"fast-backward": "&#x23EE;", "fast-forward": "&#x23ED;", "minus": "&minus;", "pause": "&#x23F8;",
         "play fa-flip-horizontal": "&#x25C0;", "play": "&#x25B6;", "plus": "+", "step-backward": "&#x23F4;",
         "step-forward": "&#x23F5;"}


def offline_player(fragment: str) -> str:
    """matplotlib's HTMLWriter player without its one outside file (the icons' stylesheet)."""
    fragment = re.sub(r'<link rel="stylesheet"\s+href="https?://[^"]*">', "", fragment)
    return re.sub(r'<i class="fa fa-([a-z -]+)"></i>', lambda m: ICONS.get(m.group(1), m.group(1)), fragment)


def animate_run(world, trace: np.ndarray, out: Path, frames: int, reach: float, ranges: dict, title: str,
                with_cases: bool, created: dict | None = None) -> int:
    """Write the animation of one run (``trace``: float64[steps + 1, len(TRACE_COLUMNS)]); returns the frames.
    ``created`` maps each case the world created to the step it is first in use (labelled new).

    The still parts (the world, the axes, the whole run's traces in grey) are drawn once and each
    frame only adds what moves (blitting); the frames reach matplotlib's writer through a figure
    that shows just the frame's pixels, so no frame redraws the axes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import LineCollection, PatchCollection

    from sins_cli.report.figures import draw_world_on

    steps = trace.shape[0] - 1
    shown = frame_steps(steps, frames)
    xy = trace[:, [COL["x"], COL["y"]]]
    cases = trace[:, COL["case"]].astype(int)
    positions = trace[:, COL["position"]].astype(int)
    colours = case_colours(cases) if with_cases else ["tab:blue"] * len(cases)
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    t = np.arange(steps + 1)

    panels = len(PARAM_NAMES) + (1 if with_cases else 0)
    fig = plt.figure(figsize=(9.6, 5.0), dpi=DPI)
    grid = fig.add_gridspec(panels, 2, width_ratios=(1.0, 1.0), wspace=0.1, hspace=0.35, left=0.01, right=0.985,
                            bottom=0.1, top=0.93)
    ax = fig.add_subplot(grid[:, 0])
    draw_world_on(ax, world)
    for p in list(ax.patches):  # the obstacles again, as one collection whose colours change
        p.remove()
    fig.text(0.01, 0.985, title, fontsize=9, va="top")
    ax.set_xlabel(("path coloured by the case in use (grey: none yet)\n" if with_cases else "")
                  + "yellow: obstacles within the sphere of influence", fontsize=7)
    moving = []

    def mover(artist):
        artist.set_animated(True)  # left out of the still background
        moving.append(artist)
        return artist

    circles = mover(ax.add_collection(PatchCollection(
        [plt.Circle((x, y), r) for x, y, r in zip(world.obs_x, world.obs_y, world.obs_r)], linewidths=1.0)))
    path = mover(ax.add_collection(LineCollection([], linewidths=1.4)))
    robot = mover(ax.plot([], [], "o", ms=5, mfc="black", mec="white")[0])
    label = mover(ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=8,
                          bbox={"facecolor": "white", "alpha": 0.8, "lw": 0}))
    traces = []
    for k, name in enumerate(PARAM_NAMES):
        a = fig.add_subplot(grid[k, 1])
        col = trace[:, COL[name]]
        a.plot(t, col, color="0.88", lw=1.0)  # the whole run, faint: where the trace is going
        lo, hi = ranges[name]
        a.set_xlim(0, max(steps, 1))
        a.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        a.set_ylabel(name.replace("_", "\n"), fontsize=7)
        a.tick_params(labelsize=6, labelbottom=k == panels - 1)
        traces.append((col, mover(a.plot([], [], color="tab:blue", lw=1.2)[0]),
                       mover(a.plot([], [], "o", color="tab:blue", ms=3)[0])))
    if with_cases:
        a = fig.add_subplot(grid[panels - 1, 1])
        a.scatter(t, positions, c="0.88", s=2, lw=0)
        matched = mover(a.scatter([], [], s=4, lw=0))
        a.set_xlim(0, max(steps, 1))
        a.set_ylim(-1.5, max(1, positions.max()) + 0.5)
        a.set_ylabel("match\nposition", fontsize=7)
        a.tick_params(labelsize=6)
    fig.axes[-1].set_xlabel("step", fontsize=7)

    def update(s: int) -> None:
        path.set_segments(segments[:s])
        path.set_color(colours[1: s + 1])
        robot.set_data([xy[s, 0]], [xy[s, 1]])
        near = sensed_obstacles(world, xy[s, 0], xy[s, 1], reach)
        circles.set_facecolors([SENSED if n else OBSTACLE for n in near])
        circles.set_edgecolors([SENSED_EDGE if n else OBSTACLE for n in near])
        text = f"step {s} of {steps}, {int(near.sum())} obstacles sensed"
        if with_cases:
            new = " (new in this world)" if created and cases[s] in created else ""
            text += f"\ncase {cases[s]}{new}, position {positions[s]}" if cases[s] >= 0 else "\nno case yet"
            matched.set_offsets(np.column_stack([t[: s + 1], positions[: s + 1]]))
            matched.set_color(colours[: s + 1])
        label.set_text(text)
        for col, line, dot in traces:
            line.set_data(t[: s + 1], col[: s + 1])
            dot.set_data([s], [col[s]])

    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    height, width = int(fig.bbox.height), int(fig.bbox.width)
    # the writer's figure: one image of exactly the frame's pixels
    screen = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    image = screen.figimage(np.zeros((height, width, 4), np.uint8), origin="upper")
    suffix = out.suffix.lower()
    if suffix == ".gif":
        writer = animation.PillowWriter(fps=FPS)
    elif suffix == ".mp4":
        writer = animation.FFMpegWriter(fps=FPS)
    else:
        writer = animation.HTMLWriter(fps=FPS, embed_frames=True, default_mode="once")
    def write(tmp: Path) -> None:
        with writer.saving(screen, tmp, DPI):
            for s in shown:
                update(int(s))
                canvas.restore_region(background)
                for artist in moving:
                    artist.axes.draw_artist(artist)
                image.set_data(np.asarray(canvas.buffer_rgba()).copy())
                writer.grab_frame()
        if suffix == ".html":
            page = offline_player(tmp.read_text(encoding="utf-8"))
            tmp.write_text(f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                           f"<title>{html.escape(title)}</title>\n</head>\n<body>\n{page}\n</body>\n</html>\n",
                           encoding="utf-8")

    try:  # through the atomic writer: a full disk leaves no partial animation, and its line names the file
        atomic_write_bytes(out, write, keep_suffix=True)
    finally:
        plt.close(fig)
        plt.close(screen)
    return len(shown)


def replay_world(overrides: list[str], out: Path, experiment: str | None = None, sequence: str | None = None,
                 replication: int = 0, index: int = 0, seed: int | None = None, file: Path | None = None,
                 system: str = "sins", frames: int = 120) -> list[str]:
    """``sins world replay``: regenerate (or load) one world, run ``system`` on it and animate the run; a
    world of a recorded run is the run's (``worlds.replay_run``). Returns the lines to print."""
    overrides = [o for o in overrides if not o.startswith("experiment=")]
    experiment = experiment or "set1"
    check_experiment(experiment)
    check_animation_path(out, "--out")
    if frames < 2:
        raise ConfigError(f"--frames: {frames} must be at least 2")
    taken: list[str] = []
    task = recorded_task(overrides, experiment, sequence, system, replication, taken) \
        if file is None and seed is None else None
    created = {}
    if task is not None:
        cfg = compose_config(overrides + [f"experiment={experiment}"])
        run = replay_run(task, index, cfg.results_dir)
        ws, world, row, trace = int(run.row["world_seed"]), run.world, run.row, run.trace
        said, created = [*taken, *run_lines(run)], dict(run.created)
        kind = task.settings["system"]["kind"]
    else:
        cfg, ws, world = chosen_world(overrides, experiment, sequence, replication, index, seed, file)
        check_system(cfg, system)
        row, trace = replay(overrides, system, world)
        said = [f"{system}: solved={row['solved']} steps={row['steps']} distance={row['distance']:.1f} "
                f"virtual_collisions={row['virtual_collisions']} ({alone_note(file, seed, experiment)})"]
        kind = cfg.systems[system].kind
    robot = cfg.robot
    reach = float(robot.safety_margin) + float(robot.sphere_of_influence)
    ranges = {n: (float(cfg.params[n][0]), float(cfg.params[n][1])) for n in PARAM_NAMES}
    name = task.point if task is not None else system
    title = (f"{name} on world_seed {ws}: " if ws is not None else f"{name} on {file.name}: ") + \
        ("solved" if row["solved"] else "not solved") + f" in {row['steps']} steps, " \
        f"{row['virtual_collisions']} virtual collisions"
    with_cases = kind_of(kind).case_library
    shown = animate_run(world, trace, out, frames, reach, ranges, title, with_cases, created)
    return [describe(ws, world), *said, f"wrote {out} ({shown} frames, {out.stat().st_size / 1e6:.1f} MB)"]
