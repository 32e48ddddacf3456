"""Draw the CRI sectors and the driving mode over highway-env's rendered frames.

Use ``render_mode="rgb_array"``. Headless: leave ``SDL_VIDEODRIVER`` unset or set it to
``offscreen`` (``dummy`` renders black frames).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shield.filter.contracts import Mode

MODE_COLOURS: dict[str, tuple[int, int, int]] = {
    Mode.AGGRESSIVE: (40, 160, 40),
    Mode.NEUTRAL: (230, 160, 0),
    Mode.CONSERVATIVE: (200, 30, 30),
}


def risk_colour(r: float, scale: float = 0.3) -> tuple[int, int, int]:
    """Green (0) -> yellow -> red (``scale`` and above)."""
    t = min(max(r / scale, 0.0), 1.0)
    if t < 0.5:
        return int(510 * t), 200, 0
    return 255, int(200 * (2 - 2 * t)), 0


def overlay(
    frame: np.ndarray,
    env: Any,
    sectors: np.ndarray,
    mode: str | None = None,
    radius: float = 15.0,
    scale: float = 0.3,
) -> np.ndarray:
    """Return ``frame`` with the sector risks drawn around the ego and the mode in a corner.

    Args:
        frame: An (H, W, 3) uint8 frame from ``env.render()``.
        env: The highway-env env that rendered it (its viewer maps metres to pixels).
        sectors: The n sector risks R_d.
        mode: The driving mode, or None.
        radius: Wedge radius [m].
        scale: Risk mapped to full red.
    """
    import pygame

    u = env.unwrapped
    viewer = getattr(u, "viewer", None)
    if viewer is None or frame is None:
        return frame
    surf = viewer.sim_surface
    ego = u.vehicle
    base = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
    layer = pygame.Surface(base.get_size(), pygame.SRCALPHA)
    n = len(sectors)
    h = float(ego.heading)
    x0, y0 = float(ego.position[0]), float(ego.position[1])
    for k, r in enumerate(sectors):
        c = 2 * math.pi * k / n
        pts = [surf.pos2pix(x0, y0)]
        for j in range(7):
            b = c - math.pi / n + (2 * math.pi / n) * j / 6
            pts.append(surf.pos2pix(x0 + radius * math.cos(h + b), y0 + radius * math.sin(h + b)))
        alpha = 60 + int(140 * min(r / scale, 1.0))
        pygame.draw.polygon(layer, (*risk_colour(float(r), scale), alpha), pts)
        pygame.draw.polygon(layer, (255, 255, 255, 90), pts, 1)
    base.blit(layer, (0, 0))
    if mode is not None:
        if not pygame.font.get_init():
            pygame.font.init()
        font = pygame.font.Font(None, 22)
        pygame.draw.rect(base, MODE_COLOURS.get(mode, (80, 80, 80)), (4, 4, 14, 14))
        base.blit(font.render(mode, True, (255, 255, 255), (0, 0, 0)), (22, 3))
    return pygame.surfarray.array3d(base).swapaxes(0, 1).copy()
