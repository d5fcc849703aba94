"""Pictures of a trial with MuJoCo's own renderer, headless (EGL or OSMesa; see :mod:`.engine`).

The trial is simulated again from its commands and trial index (the robot is deterministic, so
it is the same trial; the encoder counts are compared to make sure) and every sampled state is
a candidate frame: a toppled trial ends where it toppled, so its last frames show the topple.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import RobotError
from gaitlab.plugins.robots.mujoco.engine import load

#: picture size and the camera: on the robot's right, a little behind, looking down at it (travel is to the right)
WIDTH, HEIGHT = 480, 300
CAMERA = {"distance": 0.7, "azimuth": 70.0, "elevation": -22.0}
FPS = 15


def frames(model: Any, qpos: np.ndarray, count: int) -> list[np.ndarray]:
    """``count`` RGB images of the states ``qpos`` (n, nq), evenly spread, the camera following
    the chassis. RobotError when no OpenGL context can be made here."""
    mujoco = load()
    try:
        renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    except Exception as exc:  # no GL: MuJoCo raises what its backend raises (ImportError, RuntimeError...)
        raise RobotError(f"MuJoCo cannot render here (MUJOCO_GL={backend()}: {type(exc).__name__}: {exc}); "
                         f"install Debian's libegl1 libegl-mesa0 libgl1-mesa-dri or libosmesa6") from None
    data, camera = mujoco.MjData(model), mujoco.MjvCamera()
    camera.distance, camera.azimuth, camera.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
    images = []
    try:
        for k in np.linspace(0, len(qpos) - 1, count).astype(int):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = data.qpos[0:3]
            renderer.update_scene(data, camera)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def save_gif(images: list[np.ndarray], times: np.ndarray, path: Path, title: str) -> Path:
    """An animated GIF of ``images``, each captioned with the title and its time in the trial."""
    from PIL import Image, ImageDraw

    pictures = []
    for image, t in zip(images, times):
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture)
        draw.text((8, 6), title, fill=(20, 20, 20))
        draw.text((8, HEIGHT - 18), f"t = {t:5.2f} s", fill=(20, 20, 20))
        pictures.append(picture.convert("P", palette=Image.Palette.ADAPTIVE))
    pictures[0].save(path, save_all=True, append_images=pictures[1:], duration=int(1000 / FPS), loop=0)
    return path


def backend() -> str:
    """The OpenGL backend MuJoCo was given (``MUJOCO_GL``)."""
    import os

    return os.environ.get("MUJOCO_GL", "") or "default"
