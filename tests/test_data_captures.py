"""h4d.data.captures: a rendered recording holds the person where the masks say, survives the
16-bit PNG layout to the millimetre, and the segmentation finds the person in it; bad capture
folders are refused with the file named."""

import json

import numpy as np
import pytest
import trimesh

from h4d.data.captures import CaptureConfig, capture_points, is_capture, read_capture, render_window, write_capture
from h4d.errors import InputError
from h4d.geometry.segment import segment_person


def _walker(frames: int = 8):
    """A 1.7 m capsule that walks 0.6 m along x and swings sideways: (T, V, 3), faces."""
    capsule = trimesh.creation.capsule(height=1.3, radius=0.2, count=[16, 16])
    vertices = np.asarray(capsule.vertices)[:, [0, 2, 1]] + [0.0, 0.85, 0.0]  # Y up, feet at 0
    path = [vertices + [0.6 * t / frames, 0.0, 0.15 * np.sin(t)] for t in range(frames)]
    return np.stack(path), np.asarray(capsule.faces)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    world, faces = _walker()
    config = CaptureConfig(views=3, size_scale=0.3)
    depth, mask, cameras = render_window(world, faces, config, seed=4)
    folder = tmp_path_factory.mktemp("captures") / "walk"
    write_capture(folder, depth, cameras, 30.0, mask, {"what": "a walking capsule"})
    return folder, depth, mask, cameras


def test_the_recording_sees_the_person_where_the_masks_say(capture):
    folder, depth, mask, cameras = capture
    assert depth.shape == (3, 8, cameras[0].height, cameras[0].width) and cameras[0].width == 192
    assert mask.any(axis=(2, 3)).all()  # every camera sees the person in every frame
    # the room fills much of the image (the far walls lie beyond the sensor's 3.86 m)
    assert 0.03 < mask.mean() < 0.5 and (depth > 0).mean() > 0.3
    assert depth.max() <= 3.86 + 0.05 and depth[depth > 0].min() >= 0.5 - 0.05
    # a mask pixel's depth back-projects onto the capsule: within the noise and mm steps
    from h4d.geometry.depth import back_project

    world, _ = _walker()
    for c in range(3):
        points = back_project(np.where(mask[c, 2], depth[c, 2], 0.0), cameras[c])
        axis = world[2].mean(0)
        radial = np.linalg.norm((points - axis)[:, [0, 2]], axis=1)
        assert np.quantile(radial, 0.98) < 0.26  # radius 0.2 (+ the caps' top view, noise)


def test_the_layout_round_trips_to_the_millimetre(capture):
    folder, depth, mask, cameras = capture
    assert is_capture(folder) and not is_capture(folder / "depth")
    back = read_capture(folder)
    assert back.depth.shape == depth.shape and back.fps == 30.0 and back.names == ["cam0", "cam1", "cam2"]
    assert np.abs(back.depth - depth).max() < 1e-6 + 5e-4  # stored in whole millimetres
    assert np.array_equal(back.mask, mask)
    assert np.allclose(back.cameras[1].rotation, cameras[1].rotation)
    meta = json.loads((folder / "cameras.json").read_text())
    assert meta["format"] == "h4d-capture" and meta["source"] == {"what": "a walking capsule"}


def test_the_segmentation_finds_the_person_in_the_room(capture):
    folder, *_ = capture
    back = read_capture(folder)
    points, pixels = capture_points(back)
    result = segment_person(points)
    truth = [back.mask[:, t].reshape(-1)[pixels[t]] for t in range(back.depth.shape[1])]
    tp = sum(int((m & g).sum()) for m, g in zip(result.masks, truth))
    precision = tp / sum(int(m.sum()) for m in result.masks)
    recall = tp / sum(int(g.sum()) for g in truth)
    assert precision > 0.97 and recall > 0.9, (precision, recall)
    assert result.up is not None and result.up[1] > 0.99


def test_without_a_room_only_the_person_is_measured():
    world, faces = _walker(2)
    depth, mask, _ = render_window(world, faces, CaptureConfig(views=1, size_scale=0.2, room=False), seed=1)
    measured = depth > 0
    # the measured pixels that are not the person are flying pixels: on its silhouette's edge
    from scipy import ndimage

    near_person = ndimage.binary_dilation(mask, structure=np.ones((1, 1, 3, 3), bool))
    assert not (measured & ~mask & ~near_person).any() and not (mask & ~measured).any()
    assert (mask & measured).sum() / measured.sum() > 0.8


def test_bad_capture_folders_are_refused(capture, tmp_path):
    import shutil

    folder, *_ = capture
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "depth" / "cam1" / "000003.png").unlink()
    with pytest.raises(InputError, match="000003.png"):
        read_capture(broken)
    (broken / "depth" / "cam1" / "000003.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="unreadable"):
        read_capture(broken)
    meta = json.loads((broken / "cameras.json").read_text())
    meta["fps"] = 0
    (broken / "cameras.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="fps"):
        read_capture(broken)
    with pytest.raises(InputError, match="no cameras.json"):
        read_capture(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    world, faces = _walker(1)
    depth, mask, cameras = render_window(world, faces, CaptureConfig(views=1, size_scale=0.1), seed=0)
    with pytest.raises(InputError, match="not a capture folder"):
        write_capture(mine, depth, cameras, 30.0)
    assert (mine / "notes.txt").read_text() == "keep me"
    with pytest.raises(InputError, match="cameras"):
        CaptureConfig(views=0)
    with pytest.raises(InputError, match="sensor"):
        CaptureConfig(sensor="lidar")


def test_a_background_recording_is_removed_first(capture):
    from h4d.data.user_frames import load_capture_frames

    folder, *_ = capture
    frames, names, segmentation = load_capture_frames(folder, progress=False)
    assert len(frames) == 8 and names[0] == "frame_000000" and min(len(f) for f in frames) > 1000
    # the recording as its own background: what it holds everywhere is removed, the person with it
    with pytest.raises(InputError, match="no person found"):
        load_capture_frames(folder, progress=False, background=folder)


def test_a_handheld_camera_moves_and_its_poses_make_the_points_world_consistent(tmp_path):
    from h4d.data.captures import render_recording

    world, faces = _walker()
    config = CaptureConfig(views=2, size_scale=0.3, handheld=True)
    with pytest.raises(InputError, match="render_recording"):
        render_window(world, faces, config)
    recording = render_recording(world, faces, config, seed=4)
    for path in recording.paths:
        positions = np.array([c.position for c in path])
        travelled = np.linalg.norm(positions[-1] - positions[0])
        steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
        assert 0.15 < travelled < 0.6 and steps.max() < 0.12  # a slow walk, not jumps
        assert path[0].width == recording.cameras[0].width
    # capture_points back-projects each frame through that frame's pose: a path moved by a
    # known offset moves the points by exactly that offset
    from dataclasses import replace

    from h4d.geometry.depth import Camera

    shift = np.array([0.7, -0.2, 0.3])
    moved = [[Camera(c.position + shift, c.rotation, c.fov_deg, c.width, c.height) for c in p] for p in recording.paths]
    plain, _ = capture_points(recording, flying_pixels=False)
    shifted, _ = capture_points(replace(recording, paths=moved), flying_pixels=False)
    for a, b in zip(plain, shifted):
        np.testing.assert_allclose(b - a, np.broadcast_to(shift, a.shape), atol=1e-5)
    still, _ = capture_points(replace(recording, paths=None), flying_pixels=False)  # the mounts only
    assert np.abs(still[-1] - plain[-1]).max() > 0.05
    # the layout keeps every pose; a version-2 file, read back exactly
    folder = write_capture(
        tmp_path / "hand", recording.depth, recording.cameras, 30.0, recording.mask, paths=recording.paths
    )
    meta = json.loads((folder / "cameras.json").read_text())
    assert meta["version"] == 2 and len(meta["cameras"][1]["path"]) == len(world)
    back = read_capture(folder)
    assert np.allclose(back.camera(1, 5).position, recording.camera(1, 5).position)
    assert np.allclose(back.camera(0, 7).rotation, recording.camera(0, 7).rotation)
    # the room stays still in the world, so the segmentation still finds the moving person
    points, pixels = capture_points(back)
    result = segment_person(points)
    truth = [back.mask[:, t].reshape(-1)[pixels[t]] for t in range(len(world))]
    tp = sum(int((m & g).sum()) for m, g in zip(result.masks, truth))
    precision = tp / sum(int(m.sum()) for m in result.masks)
    recall = tp / sum(int(g.sum()) for g in truth)
    assert precision > 0.95 and recall > 0.9, (precision, recall)
    # a path that does not list every frame is refused, naming the file
    meta["cameras"][1]["path"] = meta["cameras"][1]["path"][:3]
    (folder / "cameras.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="one pose per frame.*|cameras.json"):
        read_capture(folder)


def test_a_static_capture_is_written_as_version_1(capture):
    folder, *_ = capture
    assert json.loads((folder / "cameras.json").read_text())["version"] == 1
    assert read_capture(folder).paths is None


def test_the_captures_command_writes_mounted_and_handheld_recordings(tmp_path):
    """`h4d data captures` on a built dataset (the embedded default): one folder per window."""
    from h4d.cli.main import main

    data = tmp_path / "open4d"
    assert main(["data", "build", "--embedded", "--body", "open-smpl-lite", "--points", "64", "--out", str(data)]) == 0
    out = tmp_path / "captures"
    args = ["data", "captures", str(data), "--windows", "1", "--views", "2", "--scale", "0.1"]
    assert main([*args, "-o", str(out / "mounted")]) == 0
    assert main([*args, "--handheld", "-o", str(out / "handheld")]) == 0
    mounted = read_capture(out / "mounted" / "test-0000")
    handheld = read_capture(out / "handheld" / "test-0000")
    assert mounted.paths is None and mounted.depth.shape[:2] == (2, 30)
    assert handheld.meta["source"]["handheld"] is True and len(handheld.paths[1]) == 30
    travelled = np.linalg.norm(handheld.camera(0, 29).position - handheld.camera(0, 0).position)
    assert travelled > 0.1
    assert (handheld.mask.any(axis=(2, 3))).mean() > 0.9  # the person stays in view while the camera moves


def test_the_sight_corridor_has_the_distance_of_its_geometry():
    from h4d.data.captures import sight_distance

    camera, path = np.array([[0.0, 0.0]]), np.array([[3.0, 0.0], [3.0, 0.0]])
    points = np.array([[1.5, 0.0], [0.0, 1.0], [-1.0, 0.0], [4.0, 0.0], [1.5, 2.0]])
    gap = sight_distance(points, camera, path, body_radius=0.3, camera_radius=0.6)
    # halfway: 0.45 m inside (the corridor narrows from 0.6 m at the camera to 0.3 m at the body);
    # beside or behind the camera 1 m off: 0.4 m outside; 1 m behind the body: 0.7 m outside
    np.testing.assert_allclose(gap[:4], [-0.45, 0.4, 0.4, 0.7], atol=1e-9)
    assert 1.5 < gap[4] < 2.0 - 0.45 + 1e-9  # 2 m beside the middle: nearest where the corridor is wider


@pytest.mark.parametrize("seed", [0, 20])
def test_the_furniture_never_stands_between_a_camera_and_the_person(seed):
    """Seeds 0 and 20 put a box in front of a camera before the rule (the person's legs, or
    more, hidden): every pixel that sees the person alone still sees it in the room, from
    mounted and handheld cameras alike, and the room still has its boxes."""
    from h4d.data.captures import SENSORS, make_room, render_recording
    from h4d.geometry.depth import render_depth_faces

    world, faces = _walker()
    near, far = SENSORS["azure-nfov"][3:]
    for views, handheld in ((2, False), (1, True), (1, False)):
        config = CaptureConfig(views=views, handheld=handheld, size_scale=0.15, noise=False, flying_pixels=0, dropout=0)
        capture = render_recording(world, faces, config, seed=seed)
        for c in range(views):
            for t in range(len(world)):
                depth, face = render_depth_faces(world[t], faces, capture.camera(c, t))
                alone = (face >= 0) & (depth >= near) & (depth <= far)
                assert capture.mask[c, t][alone].mean() > 0.99, (views, handheld, c, t)
    room_faces = make_room(world, np.random.default_rng(seed), [cam.position for cam in capture.cameras])[1]
    assert (len(room_faces) - 12 * 4) // 12 >= 2  # the floor, three walls, and at least two boxes


def test_segmentation_scores_count_points_and_the_worst_frame():
    """Two frames of a 2 x 3 image: frame 0's person (3 pixels) kept whole with one background
    pixel, frame 1's (2 pixels) half kept: precision 4 / 5, recall 4 / 5, worst frame 1 / 2."""
    from h4d.data.captures import Capture, segmentation_scores

    mask = np.zeros((1, 2, 2, 3), bool)
    mask[0, 0, 0, :] = True
    mask[0, 1, 1, :2] = True
    capture = Capture(depth=np.ones((1, 2, 2, 3), np.float32), cameras=[], fps=30.0, names=["c"], mask=mask)
    pixels = [np.arange(6), np.arange(6)]  # every pixel back-projected, in image order
    kept = [np.array([1, 1, 1, 1, 0, 0], bool), np.array([0, 0, 0, 1, 0, 0], bool)]
    scores = segmentation_scores(capture, pixels, kept)
    assert scores == pytest.approx({"precision": 4 / 5, "recall": 4 / 5, "frame_recall_min": 0.5})
