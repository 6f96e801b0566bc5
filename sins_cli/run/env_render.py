"""Pictures of a navigation episode for the Gymnasium environments' ``render`` (section 3.1's worlds).

``draw_frame`` rasterises one world with numpy alone: obstacles as grey discs, the goal as a
green disc of the goal radius, the robot's path as a blue line through the positions it held
at the end of each control interval (the start first), and the robot as a red disc. The image
is ``uint8[H, W, 3]``, y up, ``pixels`` pixels per world unit [px/u]; one frame of a 45 x 45
world at the default 8 px/u is 360 x 360 and takes about a millisecond.

``HumanWindow`` shows the frames in a matplotlib window (``render_mode="human"``), refreshed at
each reset and step; matplotlib draws nothing visible on a non-interactive backend.
"""

from __future__ import annotations

import numpy as np

BACKGROUND = (255, 255, 255)
OBSTACLE = (150, 150, 150)
GOAL = (40, 170, 60)
PATH = (40, 90, 220)
ROBOT = (220, 40, 40)
ROBOT_RADIUS = 0.6  # [u], as drawn; the robot is a point in the paper


def _disc(image: np.ndarray, pixels: float, cx: float, cy: float, r: float, colour) -> None:
    """Fill the pixels whose centres lie within ``r`` [u] of (cx, cy) [u] (at least one pixel's width)."""
    h, w, _ = image.shape
    r_px = max(r * pixels, 1.0)
    px, py = cx * pixels, h - cy * pixels  # image rows grow downwards
    c0, c1 = max(0, int(px - r_px)), min(w, int(px + r_px) + 2)
    r0, r1 = max(0, int(py - r_px)), min(h, int(py + r_px) + 2)
    if c0 >= c1 or r0 >= r1:
        return
    cols = np.arange(c0, c1) + 0.5
    rows = np.arange(r0, r1) + 0.5
    inside = (cols[None, :] - px) ** 2 + (rows[:, None] - py) ** 2 <= r_px ** 2
    image[r0:r1, c0:c1][inside] = colour


def _polyline(image: np.ndarray, pixels: float, points: np.ndarray, colour, width_px: int = 2) -> None:
    """A line through ``points`` float64[k, 2] [u], sampled every half pixel."""
    h, w, _ = image.shape
    if len(points) < 2:
        return
    xs, ys = [], []
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        n = max(2, int(2 * pixels * np.hypot(x1 - x0, y1 - y0)) + 1)
        t = np.linspace(0.0, 1.0, n)
        xs.append(x0 + t * (x1 - x0))
        ys.append(y0 + t * (y1 - y0))
    cols = np.concatenate(xs) * pixels
    rows = h - np.concatenate(ys) * pixels
    for dc in range(width_px):
        for dr in range(width_px):
            c = np.clip((cols - 0.5 * (width_px - 1) + dc).astype(np.int64), 0, w - 1)
            r = np.clip((rows - 0.5 * (width_px - 1) + dr).astype(np.int64), 0, h - 1)
            image[r, c] = colour


def draw_frame(width: float, height: float, obs_x: np.ndarray, obs_y: np.ndarray, obs_r: np.ndarray,
               goal: np.ndarray, goal_radius: float, path: np.ndarray, pixels: float = 8.0) -> np.ndarray:
    """The picture ``uint8[round(height * pixels), round(width * pixels), 3]`` of a world
    [0, width] x [0, height] [u] with its obstacles, its goal, and the robot's ``path``
    float64[k, 2] [u] (its last row the robot's position now)."""
    image = np.empty((max(1, round(height * pixels)), max(1, round(width * pixels)), 3), dtype=np.uint8)
    image[:] = BACKGROUND
    for x, y, r in zip(obs_x.tolist(), obs_y.tolist(), obs_r.tolist()):
        _disc(image, pixels, x, y, r, OBSTACLE)
    _disc(image, pixels, float(goal[0]), float(goal[1]), goal_radius, GOAL)
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    _polyline(image, pixels, path, PATH)
    if len(path):
        _disc(image, pixels, float(path[-1, 0]), float(path[-1, 1]), ROBOT_RADIUS, ROBOT)
    return image


class HumanWindow:
    """A matplotlib window showing the latest frame; ``fps`` frames per second at most."""

    def __init__(self, fps: float = 30.0):
        self.fps = float(fps)
        self.figure = None

    def show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self.figure is None or not plt.fignum_exists(self.figure.number):
            self.figure, ax = plt.subplots(num="sins navigation")
            ax.set_axis_off()
            self.image = ax.imshow(frame)
            plt.show(block=False)
        else:
            self.image.set_data(frame)
        self.figure.canvas.draw_idle()
        self.figure.canvas.flush_events()
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self.figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self.figure)
            self.figure = None
