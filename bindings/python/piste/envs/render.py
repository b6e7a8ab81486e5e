"""Pictures of a match with MuJoCo's own Python package: the engine's generated model loaded into a
`mujoco.MjModel`, posed from the engine's joint positions.

Headless machines render through OSMesa: when there is no display and `MUJOCO_GL` is unset, piste sets
`MUJOCO_GL=osmesa` before it first imports `mujoco` (MuJoCo reads the variable once, at import). It
does so at the first render, not when piste is imported, because OSMesa carries a hazard (see
`import_mujoco`) that a process which never renders should not take on.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from types import ModuleType
from typing import Any

import numpy as np

from piste.errors import ConfigError

RENDER_MODES = ("human", "rgb_array")
#: "side" and "top" are cameras of the model; "follow" is a side view that tracks the two players.
CAMERAS = ("side", "top", "follow")
#: The follow camera over fencers: from +x, as fencing's side camera (the left fencer on the left), a little
#: above them; its distance is `near + per_gap * gap` for fencers `gap` apart.
FENCING_FOLLOW = {"azimuth": 180.0, "elevation": -12.0, "near": 1.2, "per_gap": 1.1}
#: Over players on a free root (a model file's, sumo's ants, whose legs span about 1.6 m): the direction is
#: the model's own `side` camera's, so the follow view turns as the side view does; further back.
FREE_FOLLOW = {"near": 2.5, "per_gap": 1.2}
#: Where such a model has no `side` camera: from -y, looking down at 30 degrees.
FREE_FOLLOW_DIRECTION = (90.0, -30.0)
#: One env step is 0.05 s of simulated time.
RENDER_FPS = 20


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def default_gl() -> None:
    """OSMesa when there is no display and the user chose no backend."""
    if not has_display() and "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "osmesa"


def import_mujoco() -> ModuleType:
    """The `mujoco` package, imported so that rendering works headless and beside torch.

    OSMesa and Mesa's EGL bring the system's libLLVM into the process's global symbols (PyOpenGL
    loads them with RTLD_GLOBAL); triton's own LLVM, loaded after that, crashes the process the first
    time torch imports triton (SB3 does when it builds a policy). Loaded the other way round, the two
    coexist, so triton, where installed, is loaded first. If `mujoco` is already imported, it is
    returned as it is: import piste's rendering (or triton) before importing mujoco yourself.
    """
    if "mujoco" not in sys.modules:
        default_gl()
        if importlib.util.find_spec("triton") is not None:
            try:
                import triton  # noqa: F401
            except Exception:  # noqa: BLE001 (a broken triton is torch's problem, not rendering's)
                pass
    import mujoco

    return mujoco


def offscreen_renderer(mujoco: ModuleType, model, width: int, height: int):
    """A `mujoco.Renderer` of that size; the model's offscreen buffer is grown to hold it."""
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # GL context failures come as several types
        raise ConfigError(
            f"MuJoCo could not open an offscreen GL context ({e}); on a machine without a display, "
            "set MUJOCO_GL=osmesa (or egl) before mujoco is imported, or import piste first, which "
            f"sets it (MUJOCO_GL is {os.environ.get('MUJOCO_GL')!r} now)"
        ) from e


def check_camera(camera: str) -> None:
    if camera not in CAMERAS:
        raise ConfigError(f"unknown camera {camera!r}; choose from {', '.join(CAMERAS)}")


def check_mode(render_mode: str | None) -> None:
    """A render mode's name is checked when an env is made. `"human"` is accepted without a display
    too (Gymnasium's `check_env` makes every declared mode, and headless servers run it): such an
    env's `render()` warns once and returns None."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(f'render_mode must be None, "human" or "rgb_array", not {render_mode!r}')


NO_DISPLAY = (
    'render_mode="human" opens MuJoCo\'s viewer window, and there is no display here (DISPLAY and '
    'WAYLAND_DISPLAY are unset); use render_mode="rgb_array" for frames on a headless machine'
)


def check_display(mode: str) -> None:
    """The viewer window needs a display: ConfigError when `mode` is "human" and there is none."""
    if mode == "human" and not has_display():
        raise ConfigError(NO_DISPLAY)


def on_free_roots(mujoco: ModuleType, model) -> bool:
    """Whether the players' torsos are on free joints (a model file's players, sumo's ants), where fencers
    stand on slides."""
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left/torso")
    joint = int(model.body_jntadr[torso]) if torso >= 0 else -1
    return joint >= 0 and model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE


def side_direction(mujoco: ModuleType, model) -> tuple[float, float]:
    """The azimuth and elevation (degrees) the model's `side` camera looks in; `FREE_FOLLOW_DIRECTION` where
    the model has none."""
    side = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "side")
    if side < 0:
        return FREE_FOLLOW_DIRECTION
    # A camera looks along its frame's -z axis: the third column of its orientation matrix, negated.
    forward = -np.asarray(model.cam_mat0[side]).reshape(3, 3)[:, 2]
    azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    return azimuth, float(np.degrees(np.arcsin(np.clip(forward[2], -1.0, 1.0))))


def follow_camera(mujoco: ModuleType, model) -> tuple[Any, tuple[float, float]]:
    """The follow view's free camera (its direction set) and its (near, per_gap) distance law: fencing's
    (`FENCING_FOLLOW`) for fencers; for players on free roots, the direction of the model's `side` camera
    (`FREE_FOLLOW`)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    if not on_free_roots(mujoco, model):
        f = FENCING_FOLLOW
        cam.azimuth, cam.elevation = f["azimuth"], f["elevation"]
        return cam, (f["near"], f["per_gap"])
    cam.azimuth, cam.elevation = side_direction(mujoco, model)
    return cam, (FREE_FOLLOW["near"], FREE_FOLLOW["per_gap"])


def aim_viewer(mujoco: ModuleType, model, cam) -> None:
    """Starts the viewer's free camera `cam` where the model's `side` camera looks from, aimed at the model's
    centre, for players on free roots (the viewer's default view of sumo takes in the whole floor, the
    tatami small in its middle); fencing's viewer keeps MuJoCo's default view. The user moves it from there."""
    side = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "side")
    # A camera of the world body: its position is in world axes.
    if side < 0 or model.cam_bodyid[side] != 0 or not on_free_roots(mujoco, model):
        return
    cam.lookat[:] = model.stat.center
    cam.distance = float(np.linalg.norm(model.cam_pos[side] - model.stat.center))
    cam.azimuth, cam.elevation = side_direction(mujoco, model)


class MatchRenderer:
    """Draws one env of an engine, as an RGB frame or in MuJoCo's passive viewer.

    Args:
        model_xml: the engine's `model_xml`.
        mode: "rgb_array" or "human".
        width, height: the frame's size in pixels (rgb_array).
        camera: "side" (the model's side camera: for fencing along the piste, from the side, the left
            fencer on the left; for sumo across the tatami), "top" (the model's camera from above) or
            "follow" (a side view aimed at the midpoint of the two players' torsos, drawing back as they
            part); rgb_array only, the viewer's camera is the user's.
    """

    def __init__(self, model_xml: str, mode: str, width: int = 640, height: int = 480, camera: str = "side") -> None:
        check_mode(mode)
        check_display(mode)
        check_camera(camera)
        mujoco = import_mujoco()
        self._mujoco = mujoco
        self.mode = mode
        self.model = mujoco.MjModel.from_xml_string(model_xml)
        self.data = mujoco.MjData(self.model)
        self.camera: Any = camera  # a name, or a mujoco.MjvCamera (mujoco has no type stubs)
        if camera == "follow":
            self._torsos = [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"{s}/torso") for s in ("left", "right")
            ]
            self.camera, self._follow = follow_camera(mujoco, self.model)
        self._renderer = None
        self._viewer: Any = None
        self._viewer_threads: list = []
        if mode == "rgb_array":
            self._renderer = offscreen_renderer(mujoco, self.model, width, height)

    def _pose(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        self._mujoco.mj_forward(self.model, self.data)

    def render(self, qpos: np.ndarray) -> np.ndarray | None:
        """An (height, width, 3) uint8 frame in rgb_array mode; in human mode, updates the window."""
        self._pose(qpos)
        if self._renderer is not None:
            if not isinstance(self.camera, str):
                a, b = (self.data.xpos[i] for i in self._torsos)
                self.camera.lookat[:] = (a + b) / 2.0
                near, per_gap = self._follow
                self.camera.distance = near + per_gap * float(np.linalg.norm(a - b))
            self._renderer.update_scene(self.data, camera=self.camera)
            return self._renderer.render()
        if self._viewer is None:
            import threading

            import mujoco.viewer

            # The viewer renders on a daemon thread of its own; `close` joins it, since a thread
            # still drawing while the interpreter tears the model down crashes the process.
            before = set(threading.enumerate())
            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer_threads = [t for t in threading.enumerate() if t not in before]
            with self._viewer.lock():
                aim_viewer(self._mujoco, self.model, self._viewer.cam)
        self._viewer.sync()
        return None

    def caption(self, labels: str, values: str) -> None:
        """Text in the viewer window's top left corner (two columns, lines split by newlines); human
        mode only, from the first render on."""
        if self._viewer is not None:
            self._viewer.set_texts((None, None, labels, values))

    def is_open(self) -> bool:
        """False once the user has closed the viewer window (always True for rgb_array)."""
        return self._viewer is None or self._viewer.is_running()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            for t in self._viewer_threads:
                t.join(timeout=10)
            self._viewer = None


class EngineRenderer:
    """Renders env 0 of an engine on demand: the renderer is made at the first frame (so no GL
    context exists until one is asked for) and released by `close()`. In "human" mode without a
    display, the first frame asked for warns (naming DISPLAY) and every frame is None."""

    def __init__(self, render_mode: str | None, width: int, height: int, camera: str) -> None:
        check_camera(camera)
        self.render_mode = render_mode
        self._args = (width, height, camera)
        self._renderer: MatchRenderer | None = None
        self._warned = False

    def frame(self, engine) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self.render_mode == "human" and self._renderer is None and not has_display():
            if not self._warned:
                import gymnasium as gym

                gym.logger.warn(f"{NO_DISPLAY}; render() returns None")
                self._warned = True
            return None
        if self._renderer is None:
            w, h, cam = self._args
            self._renderer = MatchRenderer(engine.model_xml, self.render_mode, w, h, cam)
        return self._renderer.render(engine.qpos(0))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
