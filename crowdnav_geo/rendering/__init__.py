"""Rendering of crowd scenes. Importing this package does not import pygame; a renderer does."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from crowdnav_geo.rendering.renderer import CrowdRenderer

__all__ = ["CrowdRenderer", "save_gif"]


def __getattr__(name: str) -> Any:
    if name == "CrowdRenderer":
        from crowdnav_geo.rendering.renderer import CrowdRenderer

        return CrowdRenderer
    raise AttributeError(name)


def save_gif(path: Any, frames: list[Any], fps: int = 10) -> None:
    """Write ``frames`` (each ``uint8 [H, W, 3]``) as an animated GIF at ``path``, atomically."""
    from PIL import Image

    from crowdnav_geo.io import atomic_path

    if not frames:
        raise ValueError("save_gif needs at least one frame")
    images = [Image.fromarray(frame) for frame in frames]
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
        )
    # atomic_path's temporary file is private (0600); a saved clip should be readable like any file
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)
