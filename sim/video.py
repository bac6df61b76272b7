"""Headless video of a run: MuJoCo's offscreen renderer (``MUJOCO_GL=egl``), frames
captured at a fixed rate of simulated time, written as an animated GIF (Pillow).
``MUJOCO_GL`` defaults to ``egl`` at ``sim`` import (:mod:`sim`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class VideoRecorder:
    """Call it after every control tick (``ClosedLoop.run(on_tick=...)``); it renders a
    frame whenever ``1/fps`` s of simulated time have passed."""

    def __init__(self, physics, fps: float = 20.0, width: int = 480, height: int = 360):
        import mujoco

        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self._mujoco = mujoco
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 0.42, 135.0, -20.0
        self.period = 1.0 / fps
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def __call__(self, loop) -> None:
        if self.data.time + 1e-9 < self._next:
            return
        self._next += self.period
        self.camera.lookat[:] = self.data.xpos[loop.sensors.object_body]
        self.renderer.update_scene(self.data, self.camera)
        self.frames.append(self.renderer.render().copy())

    def write_gif(self, path: Path) -> None:
        from PIL import Image

        if not self.frames:
            raise ValueError("no frames were recorded")
        images = [Image.fromarray(f) for f in self.frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 * self.period), loop=0)

    def close(self) -> None:
        self.renderer.close()
