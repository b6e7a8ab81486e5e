"""Pictures of sumo (`piste replay render`, `piste watch`): every camera frames the tatami, whose colour fills
the middle of the picture with the ants on it; the follow view looks the way the model's side camera does;
`piste watch` opens the viewer on sumo; fencing's follow view is what it was. Rendering is offscreen, as for
fencing's videos (tests/test_video.py: MUJOCO_GL as the environment sets it, else OSMesa)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import piste
from conftest import piste_json
from piste.envs import render
from piste.media import video

SIZE = (160, 120)
#: The tatami's material (sim/models/sumo.xml), RGB in 0..1.
TATAMI = np.array([0.65, 0.57, 0.31])

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sumo")
    args = ("simulate", "--rules", "sumo", "--left", "pusher", "--right", "stationary", "--episodes", "1")
    piste_json(*args, "--record", str(d))
    return d / "match_000000.replay"


def _centre(frame: np.ndarray) -> np.ndarray:
    """The mean colour of the picture's middle ninth (below the scoring box's band)."""
    h, w = frame.shape[:2]
    return frame[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3].reshape(-1, 3).mean(axis=0)


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


@pytest.mark.parametrize("camera", ["side", "top", "follow"])
def test_every_camera_frames_the_tatami(replay: Path, camera: str) -> None:
    frames = np.stack(list(video.frames(video.load_playback(replay), camera, SIZE, max_frames=40)))
    assert frames.shape == (40, SIZE[1], SIZE[0], 3)
    first, last = frames[0].astype(float), frames[-1].astype(float)
    # Not empty: a lit picture with something in it, and the ants move in it.
    assert first.mean() > 40 and first.std() > 20, (first.mean(), first.std())
    assert np.any(first != last)
    centre = _centre(first)
    # The tatami's hue in the middle (from above, the light washes it towards white, but it stays yellow: blue
    # well below red and green; the follow view comes closer, so the ants take more of the middle).
    assert _cosine(centre, TATAMI) > {"top": 0.98, "follow": 0.99}.get(camera, 0.995), (camera, centre)
    assert centre[2] < 0.85 * min(centre[0], centre[1]), (camera, centre)
    # The model's cameras take in the whole tatami: the floor's grey beyond it, at the bottom corners from
    # the side, at the picture's sides from above (the follow view comes closer: the tatami fills it).
    if camera != "follow":
        corner = first[-5:, :5] if camera == "side" else first[SIZE[1] // 2 - 2 : SIZE[1] // 2 + 2, :5]
        grey = corner.reshape(-1, 3).mean(axis=0)
        assert _cosine(grey, TATAMI) < _cosine(centre, TATAMI) - 0.02, (camera, grey)


def test_the_follow_view_looks_as_the_side_camera_and_fencing_s_is_as_it_was() -> None:
    mujoco = render.import_mujoco()
    sumo = mujoco.MjModel.from_xml_string(piste.Arena("sumo").xml)
    cam, (near, per_gap) = render.follow_camera(mujoco, sumo)
    # sumo.xml's side camera: from -y, looking down at 30 degrees (its axes are written to 3 places).
    assert (round(cam.azimuth, 2), round(cam.elevation, 2)) == (90.0, -30.0)
    assert (near, per_gap) == (render.FREE_FOLLOW["near"], render.FREE_FOLLOW["per_gap"])
    foil = mujoco.MjModel.from_xml_string(piste.Arena("foil").xml)
    cam, law = render.follow_camera(mujoco, foil)
    assert (cam.azimuth, cam.elevation, law) == (180.0, -12.0, (1.2, 1.1))
    # The viewer starts at the side camera's place for the ants, and where MuJoCo puts it for fencers.
    viewer = mujoco.MjvCamera()
    render.aim_viewer(mujoco, sumo, viewer)
    assert (round(viewer.azimuth, 2), round(viewer.elevation, 2)) == (90.0, -30.0)
    assert abs(viewer.distance - np.linalg.norm(np.array([0.0, -6.5, 4.25]) - sumo.stat.center)) < 1e-9
    untouched = mujoco.MjvCamera()
    render.aim_viewer(mujoco, foil, untouched)
    assert (untouched.azimuth, untouched.elevation, untouched.distance) == (
        mujoco.MjvCamera().azimuth,
        mujoco.MjvCamera().elevation,
        mujoco.MjvCamera().distance,
    )


def test_watch_plays_sumo_in_the_viewer_window() -> None:
    from test_video import watch_on_a_display

    # The pusher's bout from the model's start, at 4 times real time.
    args = ["pusher", "stationary", "--rules", "sumo", "--episodes", "1", "--random-init", "0", "--speed", "4"]
    seen, out = watch_on_a_display(args, "piste-sumo", timeout=120)
    assert seen, "no MuJoCo viewer window appeared"
    assert "episode 1:" in out and "won by left" in out, out
