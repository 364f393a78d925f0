"""Pictures of the cart and pole: one frame as an RGB array (the environment's ``render``), and a
trajectory as an animated GIF (``invpend animate``)."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

from invpend.errors import InvalidValue
from invpend.rig.params import CONTROL_PERIOD, PlantParams


def draw_cart_pole(state, params: PlantParams, width: int = 600, height: int = 300) -> np.ndarray:
    """An RGB picture (height, width, 3) of the track, the cart and the pole at ``state``."""

    x, theta = float(state[0]), float(state[2])
    span = 2 * params.track_limit + 1.0
    scale = width / span
    ground = int(height * 0.7)

    def px(xm: float) -> float:
        return (xm + span / 2) * scale

    img = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    draw.line([(px(-params.track_limit), ground), (px(params.track_limit), ground)], fill=(0, 0, 0), width=2)
    for edge in (-params.track_limit, params.track_limit):
        draw.line([(px(edge), ground - 12), (px(edge), ground + 12)], fill=(200, 0, 0), width=3)
    cart_w, cart_h = 0.4 * scale, 0.2 * scale
    cx = px(x)
    draw.rectangle([cx - cart_w / 2, ground - cart_h, cx + cart_w / 2, ground], fill=(40, 90, 200))
    hinge = (cx, ground - cart_h)
    length = 2 * params.pole_half_length * scale * 1.5  # drawn longer than scale, so it reads at this size
    tip = (hinge[0] + length * math.sin(theta), hinge[1] - length * math.cos(theta))
    draw.line([hinge, tip], fill=(200, 120, 40), width=max(3, int(0.03 * scale)))
    r = 4
    draw.ellipse([hinge[0] - r, hinge[1] - r, hinge[0] + r, hinge[1] + r], fill=(0, 0, 0))
    return np.asarray(img, dtype=np.uint8)


MAX_FRAMES = 5000
"""The most frames a GIF is drawn with: 200 s at 25 frames per second."""


def _every(fps: int, period: float) -> int:
    return max(1, int(round(1 / (period * fps))))


def check_frames(duration: float, fps: int, period: float = CONTROL_PERIOD) -> None:
    """:class:`~invpend.errors.InvalidValue` before any work if a GIF of ``duration`` seconds at ``fps`` (of a rig
    of control period ``period``) would hold more than :data:`MAX_FRAMES` frames."""
    frames = math.ceil(duration / (period * _every(fps, period)))
    if frames > MAX_FRAMES:
        raise InvalidValue(f"{frames} frames ({duration:g} s at {fps} per second) is more than a GIF of {MAX_FRAMES} "
                           f"takes: a shorter --duration or fewer --fps")


def write_gif(traj, params: PlantParams, path, label: str, fps: int = 25) -> int:
    """Draw ``traj`` (an :class:`~invpend.evaluation.simulate.Trajectory`) frame by frame into the GIF ``path``,
    ``fps`` frames per second of simulated time, each captioned with ``label``, the time and the force.

    :return: the number of frames written
    :raises InvalidValue: for more than :data:`MAX_FRAMES` frames (a GIF holds them all in memory)
    """
    period = params.control_period
    every = _every(fps, period)
    check_frames(len(traj.t) * period, fps, period)
    frames = []
    for k in range(0, len(traj.t), every):
        img = Image.fromarray(draw_cart_pole(traj.states[k], params))
        force = 0 if k >= len(traj.force) - 1 else traj.force[k]
        ImageDraw.Draw(img).text((10, 10), f"{label}  t = {traj.t[k]:5.2f} s  F = {force:+6.2f} N", fill=(0, 0, 0))
        frames.append(img.convert("P", palette=Image.Palette.ADAPTIVE))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return len(frames)
