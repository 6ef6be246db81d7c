"""h4d.geometry.plane and h4d.geometry.segment on scenes with a known answer: a floor, walls,
a box and a moving person-sized body; flying pixels between two surfaces."""

import numpy as np
import pytest

from h4d.errors import InputError
from h4d.geometry.plane import fit_plane
from h4d.geometry.segment import SegmentConfig, drop_flying_pixels, segment_person


def _grid(low, high, step, rng, noise=0.0):
    """Points on an axis-aligned rectangle (one of low/high's coordinates equal)."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    axes = [np.arange(a, b + 1e-9, step) if b > a else np.array([a]) for a, b in zip(low, high)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return points + rng.normal(0, noise, points.shape)


def _person(centre, rng, n=4000):
    """A 1.7 m standing capsule-ish body (a cylinder of radius 0.18 m) with an arm that moves."""
    angle = rng.uniform(0, 2 * np.pi, n)
    height = rng.uniform(0.0, 1.7, n)
    body = np.stack([0.18 * np.cos(angle), height, 0.18 * np.sin(angle)], 1)
    return body + np.asarray(centre)


def _scene(frames=10, seed=0, tilt=None):
    rng = np.random.default_rng(seed)
    floor = _grid((-3, 0, -3), (3, 0, 3), 0.04, rng, 0.005)
    wall = _grid((-3, 0, -3), (3, 2.5, -3), 0.04, rng, 0.005)
    side = _grid((3, 0, -3), (3, 2.5, 3), 0.04, rng, 0.005)
    box = np.concatenate(
        [_grid((1.5, 0, 1.5), (2.1, 0.7, 1.5), 0.03, rng), _grid((1.5, 0.7, 1.5), (2.1, 0.7, 2.1), 0.03, rng)]
    )
    room = np.concatenate([floor, wall, side, box])
    scenes, truths = [], []
    for t in range(frames):
        person = _person((-0.8 + 0.12 * t, 0.0, 0.2), rng)
        person = person[person[:, 1] > 0.02]  # the soles are in the floor's band anyway
        stray = rng.uniform(-3, 3, (20, 3)) * [1, 0.4, 1] + [0, 1.2, 0]  # isolated outliers in the air
        points = np.concatenate([room + rng.normal(0, 0.003, room.shape), person, stray])
        truth = np.zeros(len(points), bool)
        truth[len(room) : len(room) + len(person)] = True
        if tilt is not None:
            points = points @ tilt.T
        scenes.append(points)
        truths.append(truth)
    return scenes, truths


def _on_floor(floor, person, rng):
    """One frame: the floor (with fresh sensor noise) and the person's points after it, and the
    truth mask (N,) of the person's."""
    points = np.concatenate([floor + rng.normal(0, 0.002, floor.shape), person])
    return points, np.arange(len(points)) >= len(floor)


def _precision_recall(masks, truths):
    tp = sum(int((m & t).sum()) for m, t in zip(masks, truths))
    return tp / max(1, sum(int(m.sum()) for m in masks)), tp / sum(int(t.sum()) for t in truths)


def test_fit_plane_finds_the_dominant_plane_and_respects_a_normal_hint():
    rng = np.random.default_rng(1)
    floor = _grid((-2, 0.3, -2), (2, 0.3, 2), 0.05, rng, 0.002)
    wall = _grid((-2, 0.3, -2), (2, 1.3, -2), 0.05, rng, 0.002)
    plane = fit_plane(np.concatenate([floor, wall[: len(wall) // 3]]), threshold=0.01)
    assert abs(abs(plane.normal[1]) - 1) < 1e-3 and abs(abs(plane.offset) - 0.3) < 2e-3
    # the wall is the larger set here; the hint keeps the floor
    points = np.concatenate([floor[::8], wall])
    assert abs(fit_plane(points, threshold=0.01).normal[2]) > 0.999
    hinted = fit_plane(points, threshold=0.01, near_normal=(0, 1, 0), max_angle_deg=20)
    assert hinted.normal[1] > 0.999 and abs(hinted.distance(np.array([[0, 0.3, 0]]))[0]) < 2e-3
    assert fit_plane(np.zeros((2, 3))) is None
    with pytest.raises(InputError, match="NaN"):
        fit_plane(np.full((5, 3), np.nan))


def test_the_person_is_kept_and_the_room_removed():
    scenes, truths = _scene()
    result = segment_person(scenes)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97, (precision, recall)
    assert result.up is not None and result.up[1] > 0.999  # the floor's normal, towards the person
    assert result.stats["planes"] >= 3 and not result.stats["empty_frames"]


def test_up_is_found_when_the_world_is_not_y_up():
    # the same scene with Z up (a 90 degree turn about X): the floor's normal is the answer
    turn = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    scenes, truths = _scene(tilt=turn)
    result = segment_person(scenes)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97
    assert result.up[2] > 0.999


def test_a_background_recording_and_a_box_limit_what_is_kept():
    scenes, truths = _scene(frames=1)  # one frame: nothing moves, the largest component wins
    rng = np.random.default_rng(7)
    # a second, larger object than the person: without help it is chosen
    big = _grid((-2.5, 0.05, 1.0), (-1.2, 1.9, 1.0), 0.02, rng)
    frame = np.concatenate([scenes[0], big])
    truth = np.concatenate([truths[0], np.zeros(len(big), bool)])
    alone = segment_person([frame])
    assert _precision_recall(alone.masks, [truth])[0] < 0.5
    boxed = segment_person([frame], SegmentConfig(bbox=(-1.5, -0.1, -0.5, 0.0, 2.0, 1.0)))
    assert min(_precision_recall(boxed.masks, [truth])) > 0.95
    empty_room = np.concatenate([scenes[0][~truths[0]], big])
    cleared = segment_person([frame], background=empty_room)
    assert min(_precision_recall(cleared.masks, [truth])) > 0.9


def test_flying_pixels_between_two_surfaces_are_dropped():
    depth = np.full((40, 40), 3.0)
    depth[10:30, 10:30] = 1.5  # a near square in front of a far wall
    flying = depth.copy()
    flying[20, 9] = 2.2  # between the two, on the silhouette edge
    flying[5, 5] = 2.9  # a lone pixel off the wall by 10 cm
    cleaned = drop_flying_pixels(flying)
    assert cleaned[20, 9] == 0 and cleaned[5, 5] == 0
    # the true surfaces keep every pixel, edges included
    kept = drop_flying_pixels(depth)
    assert np.array_equal(kept, depth)
    with pytest.raises(InputError, match="H, W"):
        drop_flying_pixels(np.zeros(5))


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="at least one frame"):
        segment_person([])
    with pytest.raises(InputError, match="frame 1"):
        segment_person([np.zeros((10, 3)), np.zeros((4, 2))])
    with pytest.raises(InputError, match="bbox"):
        SegmentConfig(bbox=(0, 0, 0, -1, 1, 1))
    with pytest.raises(InputError, match="voxel_m"):
        SegmentConfig(voxel_m=0)
    with pytest.raises(InputError, match="max_beyond_fraction"):
        SegmentConfig(max_beyond_fraction=1.0)


def test_furniture_a_moving_camera_turns_to_is_not_motion():
    """A handheld camera pans from the person alone onto a box beside it: the box is measured
    only from frame 10 on. Counted against every frame, its voxels look like motion and the
    bigger box wins; counted against the frames the camera looked at them, they are still."""
    from h4d.geometry.depth import Camera

    rng = np.random.default_rng(3)
    cube = lambda low, high, step: np.concatenate(  # noqa: E731  (its six faces)
        [_grid((low[0], low[1], z), (high[0], high[1], z), step, rng) for z in (low[2], high[2])]
        + [_grid((x, low[1], low[2]), (x, high[1], high[2]), step, rng) for x in (low[0], high[0])]
        + [_grid((low[0], y, low[2]), (high[0], y, high[2]), step, rng) for y in (low[1], high[1])]
    )
    box = cube((1.3, 0.1, -0.4), (2.1, 0.9, 0.4), 0.02)  # ~9,600 points, more than the person's
    frames, scenes, truths, views = 30, [], [], []
    for t in range(frames):
        person = _person((-0.6 + 0.02 * t, 0.0, 0.0), rng)
        aim = (-1.0, 1.0, 0.0) if t < 10 else (0.6, 1.0, 0.0)  # the pan: before it the box is out of view
        camera = Camera.look_at((aim[0], 1.0, 3.5), aim, fov_deg=50, width=200, height=200)
        seen = box if t >= 10 else box[:0]
        scenes.append(np.concatenate([person, seen + rng.normal(0, 0.002, seen.shape)]))
        truths.append(np.arange(len(scenes[-1])) < len(person))
        views.append([camera])
    # the box really is out of the first camera's image and in the second's
    local = (box.mean(0) - views[0][0].position) @ views[0][0].rotation
    assert abs(views[0][0].focal * local[0] / -local[2]) > 100
    blind = segment_person(scenes)
    assert _precision_recall(blind.masks, truths)[0] < 0.5  # the box taken for the person
    looked = segment_person(scenes, views=views)
    precision, recall = _precision_recall(looked.masks, truths)
    assert precision > 0.99 and recall > 0.95, (precision, recall)
    with pytest.raises(InputError, match="frames of cameras"):
        segment_person(scenes, views=views[:5])


def _cube(low, high, step, rng):
    """Points on the six faces of an axis-aligned box."""
    return np.concatenate(
        [_grid((low[0], low[1], z), (high[0], high[1], z), step, rng) for z in (low[2], high[2])]
        + [_grid((x, low[1], low[2]), (x, high[1], high[2]), step, rng) for x in (low[0], high[0])]
        + [_grid((low[0], y, low[2]), (high[0], y, high[2]), step, rng) for y in (low[1], high[1])]
    )


def test_a_person_who_stops_moving_is_still_the_person():
    """The person walks for 5 frames and stands still for 25, beside a box with more points,
    with a few stray pixels in the air each frame: in the still frames neither the box (larger)
    nor a stray pixel (all of it "moving") is the person; the one who moved is."""
    rng = np.random.default_rng(11)
    floor = _grid((-3, 0, -3), (3, 0, 3), 0.05, rng, 0.003)
    box = _cube((1.2, 0.0, -0.5), (2.2, 1.2, 0.5), 0.025, rng)  # ~11,000 points, the person 4,000
    scenes, truths = [], []
    for t in range(30):
        person = _person((-0.8 + 0.1 * min(t, 4), 0.0, 0.2), rng)
        person = person[person[:, 1] > 0.06]
        stray = rng.uniform(-2.5, 2.5, (12, 3)) * [1, 0.4, 1] + [0, 1.2, 0]
        still = np.concatenate([floor, box]) + rng.normal(0, 0.002, (len(floor) + len(box), 3))
        scenes.append(np.concatenate([still, person, stray]))
        truths.append(np.r_[np.zeros(len(still), bool), np.ones(len(person), bool), np.zeros(len(stray), bool)])
    result = segment_person(scenes)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97, (precision, recall)
    assert not result.stats["empty_frames"]


def test_a_narrow_floor_under_the_scene_is_removed_but_a_plane_through_the_person_is_not():
    """A floor seen as a 1.5 m strip (std 0.43 m across it, under the 0.5 m a free-standing plane
    needs) with nothing below it is room; the person on it stays whole."""
    rng = np.random.default_rng(12)
    floor = _grid((-3, 0, -0.6), (3, 0, 0.9), 0.03, rng, 0.003)
    scenes, truths = [], []
    for t in range(10):
        person = _person((-0.8 + 0.12 * t, 0.0, 0.2), rng)
        person = person[person[:, 1] > 0.06]
        points, truth = _on_floor(floor, person, rng)
        scenes.append(points)
        truths.append(truth)
    result = segment_person(scenes)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97, (precision, recall)
    assert result.stats["planes"] == 1 and result.up is not None and result.up[1] > 0.999
    # the same floor with room beneath it (a floor that is not the scene's bound) needs the full spread
    below = _grid((-3, -1.0, -0.6), (3, -1.0, 0.9), 0.03, rng)[::2] + [0, 0, 0]
    below = np.concatenate([below + [0, k * 0.2, 0] for k in range(4)])  # clutter under it
    lifted = segment_person([np.concatenate([s, below]) for s in scenes])
    assert all(abs(plane.normal[1]) < 0.9 or abs(plane.offset) > 0.05 for plane in lifted.planes)


def test_what_a_moving_camera_leaves_out_of_range_is_not_motion():
    """A handheld camera backs away from the person and a box behind them: from frame 15 on the
    box is beyond the sensor's range (its pixels are empty) though still in the image. Counted
    as looked at, its voxels look like motion and the bigger box wins; a voxel further than the
    furthest point a camera measured is not looked at."""
    from h4d.geometry.depth import Camera

    rng = np.random.default_rng(13)
    box = _cube((-0.5, 0.1, -2.5), (0.5, 1.1, -1.5), 0.02, rng)  # ~15,000 points, behind the person
    scenes, truths, views = [], [], []
    for t in range(30):
        person = _person((0.5 + 0.02 * t, 0.0, 0.0), rng)
        camera = Camera.look_at((0.2, 1.0, 2.5 + 0.05 * t), (0.0, 0.8, -1.0), fov_deg=60, width=200, height=200)
        seen = box if t < 15 else box[:0]
        scenes.append(np.concatenate([person, seen + rng.normal(0, 0.002, seen.shape)]))
        truths.append(np.arange(len(scenes[-1])) < len(person))
        views.append([camera])
    # the box stays in the image after it drops out of range
    local = (box.mean(0) - views[-1][0].position) @ views[-1][0].rotation
    assert abs(views[-1][0].focal * local[0] / -local[2]) < 100 and -local[2] > 0
    result = segment_person(scenes, views=views)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.95, (precision, recall)


def test_a_limb_split_off_by_a_gap_is_kept_with_the_body():
    """An arm held out and swinging, whose shoulder is hidden in every other frame (one camera's
    occlusion does this): then the rest of the arm is a second component. It touched the body
    the frame before, and it moves, so it is kept; a still box the person touches is not."""
    rng = np.random.default_rng(14)
    floor = _grid((-3, 0, -3), (3, 0, 3), 0.05, rng, 0.003)
    scenes, truths = [], []
    for t in range(20):
        centre = np.array([-0.5 + 0.03 * t, 0.0, 0.2])
        body = _person(centre, rng, n=3000)
        body = body[body[:, 1] > 0.06]
        reach = rng.uniform(0.18, 0.8, 1000)
        arm = centre + np.stack(
            [reach, 1.4 + 0.15 * np.sin(t / 2) + 0.02 * rng.normal(size=1000), 0.02 * rng.normal(size=1000)], 1
        )
        if t % 2:
            arm = arm[reach > 0.4]  # the shoulder hidden: a 22 cm gap
        scenes.append(np.concatenate([floor + rng.normal(0, 0.002, floor.shape), body, arm]))
        truths.append(np.arange(len(scenes[-1])) >= len(floor))
    result = segment_person(scenes)
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97, (precision, recall)
    # a person who walks up to a low box, touches it (within a voxel) and walks back: where they
    # touch they are one component, and the still box is not carried along before or after
    box = _cube((0.15, 0.0, -0.3), (0.8, 0.8, 0.7), 0.025, rng)
    scenes, truths = [], []
    for t in range(20):
        person = _person((-0.6 + 0.06 * min(t, 19 - t), 0.0, 0.2), rng)
        person = person[person[:, 1] > 0.06]
        scenes.append(np.concatenate([floor + rng.normal(0, 0.002, floor.shape), box, person]))
        truths.append(np.arange(len(scenes[-1])) >= len(floor) + len(box))
    touched = segment_person(scenes)
    on_box = [int(mask[len(floor) : len(floor) + len(box)].sum()) for mask in touched.masks]
    assert max(on_box[8:12]) > 0.5 * len(box)  # merged where they touch
    assert sum(on_box[:5] + on_box[15:]) == 0, on_box
    assert _precision_recall(touched.masks, truths)[1] > 0.97


def test_a_still_leg_split_off_by_a_hidden_knee_is_kept():
    """The leg a person stands on does not move; where its knee is hidden (two frames in three:
    one camera's occlusion does this) the shin is a still component 25 cm below the body. It
    belongs to the person's object over time, is small and close, so it is kept in every frame;
    a still stool as close that the person never touches is not."""
    rng = np.random.default_rng(15)
    floor = _grid((-3, 0, -3), (3, 0, 3), 0.05, rng, 0.003)
    stool = _cube((0.35, 0.0, 0.1), (0.6, 0.45, 0.35), 0.025, rng)

    def limb(x, z, low, high, radius, n):
        angle, height = rng.uniform(0, 2 * np.pi, n), rng.uniform(low, high, n)
        return np.stack([x + radius * np.cos(angle), height, z + radius * np.sin(angle)], 1)

    shin = limb(-0.08, 0.2, 0.06, 0.3, 0.06, 600)
    scenes, truths, shin_at = [], [], []
    for t in range(20):
        torso = _person((0.0, 0.0, 0.2), rng, n=3000)
        torso = torso[torso[:, 1] > 0.55]
        reach = rng.uniform(0.18, 0.8, 800)
        arm = np.stack(
            [reach, 1.4 + 0.15 * np.sin(t / 2) + 0.02 * rng.normal(size=800), 0.2 + 0.02 * rng.normal(size=800)], 1
        )
        knee = limb(-0.08, 0.2, 0.3, 0.55, 0.07, 400) if t % 3 == 0 else np.zeros((0, 3))
        still = np.concatenate([floor, stool]) + rng.normal(0, 0.002, (len(floor) + len(stool), 3))
        person = np.concatenate([torso, arm, knee, shin + rng.normal(0, 0.002, shin.shape)])
        scenes.append(np.concatenate([still, person]))
        truths.append(np.arange(len(scenes[-1])) >= len(still))
        shin_at.append(np.arange(len(scenes[-1]) - len(shin), len(scenes[-1])))
    result = segment_person(scenes)
    for t, (mask, shin_ids) in enumerate(zip(result.masks, shin_at)):
        assert mask[shin_ids].mean() > 0.95, (t, mask[shin_ids].mean())
        assert not mask[len(floor) : len(floor) + len(stool)].any(), t
    precision, recall = _precision_recall(result.masks, truths)
    assert precision > 0.99 and recall > 0.97, (precision, recall)


def test_the_crumbs_left_where_the_person_is_hidden_are_not_the_person():
    """The person is out of view for two frames but for a few pixels (a hand at the image's
    edge): those crumbs are not the person, and the frames beside them still find the whole
    person on both sides of the gap."""
    rng = np.random.default_rng(16)
    floor = _grid((-3, 0, -3), (3, 0, 3), 0.05, rng, 0.003)
    scenes, truths = [], []
    for t in range(8):
        person = _person((-0.6 + 0.06 * t, 0.0, 0.2), rng)
        person = person[person[:, 1] > 0.06]
        if t in (3, 4):
            person = person[np.argsort(person[:, 1])[-6:]]  # six points of the crown
        points, truth = _on_floor(floor, person, rng)
        scenes.append(points)
        truths.append(truth)
    result = segment_person(scenes, SegmentConfig(min_neighbours=1))
    assert result.stats["empty_frames"] == [3, 4]
    for t in (0, 1, 2, 5, 6, 7):
        assert result.masks[t][truths[t]].mean() > 0.97, t


def test_tiny_and_sparse_recordings():
    """A handful of points per frame is segmented without failing (a plane needs three points
    in the frame that holds it), and a sparse floor (30 points over 2 x 2 m per frame: no two in
    one 10 cm cell) is still one piece, a plane, and removed."""
    rng = np.random.default_rng(15)
    for points in (3, 4, 10, 40):
        for frames in (1, 2, 5):
            result = segment_person([rng.normal(size=(points, 3)) for _ in range(frames)])
            assert [len(mask) for mask in result.masks] == [points] * frames
    floor = [np.c_[rng.uniform(-1, 1, 30), np.zeros(30), rng.uniform(-1, 1, 30)] for _ in range(5)]
    result = segment_person(floor)
    assert result.stats["planes"] == 1 and abs(result.planes[0].normal[1]) > 0.999
    assert result.stats["person_points"] == 0
