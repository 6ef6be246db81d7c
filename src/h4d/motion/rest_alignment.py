"""How each SMPL joint sits in its source joint's frame: the rest alignment of retargeting.

Retargeting gives SMPL joint j the world rotation G_j(t) = W_s(t) C_j, where W_s is the
world rotation of its source joint s and C_j a constant rotation (SMPL's T-pose frame of
j, expressed in s's own frame); a swing then puts the bone exactly on the source's. C_j is
found in one of two ways:

- from a reference pose that is a T-pose (an ASF rest, cgspeed's added T-pose frame,
  `--reference-frame`, `--tpose`): C_j = W_ref,sᵀ A_j, where A_j turns the SMPL rest bones
  onto the reference's bones (Kabsch), except the twist of the knees' and elbows' limbs and of
  the ankles, which comes from the hinges as below (`with_hinge_twist`; the toes turn with
  the foot);
- inferred from the skeleton and the motion, when no T-pose is known (a rig whose
  zero-rotation pose is contorted, bones along their own axes): each bone's direction is
  the aimed joint seen from the bone's own frame; its twist comes from the hinge of the
  knee or elbow (the axis the shin or forearm turns about, from how the limb bends) or,
  elsewhere, from the parent's alignment carried over by the mean relative rotation of the
  two joints over the clip, so that the clip's mean posture is CMU's training motions'
  (spine, neck, collars: `MEAN_POSTURE_JOINTS`) or the rest pose. The skeleton's own
  offsets add what a T-pose would show (`Skeleton`): a bone reaching a mapped joint
  through unmapped ones (the spine) points along its first segment, as a straight T-pose
  chain does, and where no segment gives the pelvis's up (an ASF root) it is the world's up;
  SMPL's end joints (head, hands, toes) point along their source joint's only child (an end
  site); a head's two eyes give its left-right axis and the world's up its pitch; a hand with
  index and little finger joints gives the wrist's twist by the line across its knuckles (forward in
  SMPL's palms-down T-pose). The twist of the hands, of wrists without fingers and of a head
  without eyes still comes from the mean posture alone (docs/motion.md has what that costs).

Both use only world positions and vectors expressed in each joint's own frame, so a rig
that re-expresses its joints in other local frames gets the same SMPL poses.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.body.rotations import angle_between, kabsch, rotation_angle, rotation_between
from h4d.errors import InputError

SMPL_INDEX = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
SMPL_CHILDREN = {i: [c for c, p in enumerate(SMPL_PARENTS) if p == i] for i in range(len(SMPL_PARENTS))}
# Multi-child SMPL joints: the left-right pair and the joint their "up" points to.
MULTI_CHILD = {"pelvis": (("right_hip", "left_hip"), "neck"), "spine3": (("right_shoulder", "left_shoulder"), "neck")}

# Hinged limbs: (upper joint, hinge joint, end joint) and the hinge axis in SMPL's T-pose
# (Y up, facing +Z, the body's left at +X): the knee bends the shin backwards, so
# thigh x shin points along +X; the elbow bends the forearm forwards, so upper arm x
# forearm is -Y on the left arm (along +X) and +Y on the right (along -X).
HINGES = {
    "left_knee": (("left_hip", "left_knee", "left_ankle"), np.array([1.0, 0.0, 0.0])),
    "right_knee": (("right_hip", "right_knee", "right_ankle"), np.array([1.0, 0.0, 0.0])),
    "left_elbow": (("left_shoulder", "left_elbow", "left_wrist"), np.array([0.0, -1.0, 0.0])),
    "right_elbow": (("right_shoulder", "right_elbow", "right_wrist"), np.array([0.0, 1.0, 0.0])),
}
# The joints whose twist a hinge sets: both bones of the limb.
HINGED_BONES = {upper: hinge for hinge, ((upper, _, _), _) in HINGES.items()} | {h: h for h in HINGES}
# Bones whose twist comes from a hinge they do not bend about, with or without a T-pose: the
# ankle turns about an axis close to the knee's, so the foot's left-right axis follows it. (A
# reference pose does not set it: CMU's ASF rest stands with each leg 20 deg out from the
# vertical and the feet flat, so its feet, aligned on that rest, lie rolled 19 deg on their
# outer edges whenever the actor stands; on the hinge they are flat, as in cgspeed's BVH of
# the same captures: docs/motion.md "Foot roll".)
HINGE_CARRIED = {"left_ankle": "left_knee", "right_ankle": "right_knee"}
# SMPL joints with no twist of their own that turn with their parent when the parent's twist
# comes from a hinge rather than the reference pose: the toes with the foot.
TURNS_WITH_PARENT = {"left_foot": "left_ankle", "right_foot": "right_ankle"}
# A hinge is only trusted when the limb bends: mean |sin(bend)| over the clip.
MIN_MEAN_BEND_SIN = np.sin(np.radians(8.0))

Pair = tuple[str, int, int, int, int]  # (label, smpl_from, smpl_to, source_from, source_to)

# SMPL's end joints (no child joint) and the direction their segment points in SMPL's
# T-pose (Y up, facing +Z, the body's left at +X): the head up, the hands out, the toes
# forward.
LEAF_AXES = {
    "head": np.array([0.0, 1.0, 0.0]),
    "left_hand": np.array([1.0, 0.0, 0.0]),
    "right_hand": np.array([-1.0, 0.0, 0.0]),
    "left_foot": np.array([0.0, 0.0, 1.0]),
    "right_foot": np.array([0.0, 0.0, 1.0]),
}
LEFT = np.array([1.0, 0.0, 0.0])  # SMPL's T-pose: the body's left
UP = np.array([0.0, 1.0, 0.0])  # SMPL's (and every source world's, after reading) up
# The world's up stands for a joint's mean up (the pelvis's, the head's) only in a clip that is
# mostly upright: the median of the chain above it (pelvis to neck, neck to head) within this of
# up (a crawl or a swim keeps the other cues).
UPRIGHT_DEG = 45.0
# The joints whose twist, with no cue of their own, follows the training motions' mean
# posture rather than the rest pose (`packaged_mean_posture`): the trunk and the collars,
# where clips and rigs agree (no-T-pose error 10.5 -> 2.1 deg on the collars). The head, wrists
# and hands keep the rest pose: their mean posture differs by rig convention and by clip more
# than the prior would fix (docs/motion.md "Rig invariance").
MEAN_POSTURE_JOINTS = ("spine1", "spine2", "spine3", "neck", "left_collar", "right_collar")
# The wrist and hand of a rig whose hand has index and little finger joints take their twist
# from the line across the knuckles (index minus little finger), which in SMPL's T-pose
# (palms down) runs forward: SMPL joint -> the SMPL joint whose source joint holds the fingers.
KNUCKLE_JOINTS = {
    "left_wrist": "left_wrist",
    "left_hand": "left_wrist",
    "right_wrist": "right_wrist",
    "right_hand": "right_wrist",
}
KNUCKLES = np.array([0.0, 0.0, 1.0])
MIN_SEGMENT = 0.2  # a first segment shorter than this fraction of its chain gives no direction
MAX_LEAF_TURN = 45.0  # degrees an end joint's child may turn from the bone into it (mean posture)


class Skeleton:
    """The source rig's hierarchy and rest offsets (each child's offset in its parent's own
    frame, the frame `inferred` works in), for the cues a T-pose would give."""

    def __init__(self, parents, offsets, names: list[str] | None = None):
        self.parents = [int(p) for p in parents]
        self.offsets = np.asarray(offsets, dtype=np.float64)
        self.names = list(names) if names is not None else [""] * len(self.parents)
        self.children = {j: [c for c, p in enumerate(self.parents) if p == j] for j in range(len(self.parents))}

    def eyes(self, head: int) -> tuple[int, int] | None:
        """The head's two children named like eyes (either order), if it has them."""
        eyes = [c for c in self.children[head] if "eye" in self.names[c].lower()]
        return (eyes[0], eyes[1]) if len(eyes) == 2 else None

    def knuckles(self, hand: int) -> np.ndarray | None:
        """The line across a hand's knuckles in its own frame (index finger's base minus the
        little finger's), when both are children of the hand (rigid in its frame)."""

        def child(*words):
            found = [c for c in self.children[hand] if any(w in self.names[c].lower() for w in words)]
            return found[0] if len(found) == 1 else None

        index, pinky = child("index"), child("pinky", "little", "pinkie")
        if index is None or pinky is None:
            return None
        line = self.offsets[index] - self.offsets[pinky]
        return line if np.linalg.norm(line) > 1e-6 else None

    def first_segment(self, start: int, end: int) -> np.ndarray | None:
        """The offset of `start`'s child on the way to its descendant `end` (in start's frame),
        when `end` is not a direct child and that segment is not negligibly short."""
        joint, length = end, 0.0
        while joint >= 0 and self.parents[joint] != start:
            length += np.linalg.norm(self.offsets[joint])
            joint = self.parents[joint]
        if joint < 0 or joint == end:
            return None
        first = self.offsets[joint]
        return first if np.linalg.norm(first) >= MIN_SEGMENT * (length + np.linalg.norm(first)) else None

    def only_child(self, joint: int) -> np.ndarray | None:
        """The offset of `joint`'s one child (an end site, or the next bone); None when it has
        several (a head's eyes and jaw do not say where the head points)."""
        kids = [c for c in self.children[joint] if np.linalg.norm(self.offsets[c]) > 1e-6]
        return self.offsets[kids[0]] if len(kids) == 1 else None


def pairs_for(name: str, src: dict[str, int], aim: dict[str, int]) -> list[Pair]:
    """The directions SMPL joint `name` is aligned on: (label, smpl_from, smpl_to,
    source_from, source_to), one per bone (two, left-right and up, for the pelvis and spine3)."""
    j = SMPL_INDEX[name]
    if name in MULTI_CHILD:
        (right, left), up = MULTI_CHILD[name]
        out = []
        if right in src and left in src:
            out.append((f"{name} left-right", SMPL_INDEX[right], SMPL_INDEX[left], src[right], src[left]))
        far = aim.get(name, src.get(up))
        if far is not None and far != src[name]:
            out.append((f"{name} up", j, SMPL_INDEX[up], src[name], far))
        return out
    kids = SMPL_CHILDREN[j]
    if len(kids) != 1:
        return []
    child = SMPL_JOINT_NAMES[kids[0]]
    far = aim.get(name, src.get(child))
    if far is None or far == src[name]:
        return []
    return [(f"{name}->{child}", j, kids[0], src[name], far)]


def from_reference(
    ref_rot: np.ndarray,
    ref_pos: np.ndarray,
    src: dict[str, int],
    aim: dict[str, int],
    rest_joints: np.ndarray,
    names: list[str],
    path=None,
) -> dict[int, np.ndarray]:
    """C_j for every mapped SMPL joint from a T-pose reference: world rotations (J, 3, 3)
    and positions (J, 3) of the source in that pose."""
    out = {}
    for name, s in src.items():
        dirs = _direction_pairs(name, src, aim, ref_pos, rest_joints, names, path)
        align = np.eye(3) if not dirs else kabsch(np.array([d for d, _ in dirs]), np.array([r for _, r in dirs]))
        out[SMPL_INDEX[name]] = ref_rot[s].T @ align
    return out


def inferred(
    world_rot: np.ndarray,
    world_pos: np.ndarray,
    src: dict[str, int],
    aim: dict[str, int],
    rest_joints: np.ndarray,
    hinges: dict,
    path=None,
    skeleton: Skeleton | None = None,
    mean_posture: np.ndarray | None = None,
) -> dict[int, np.ndarray]:
    """C_j for every mapped SMPL joint without a reference pose, from the clip itself:
    world rotations (T, J, 3, 3) and positions (T, J, 3), the clip's `hinge_axes`, when given
    the rig's `Skeleton` (its offsets and names: the straight-chain, end-joint and eye cues),
    and the SMPL local rotations (24, 3, 3) a clip holds on average (`mean_posture`: the prior
    of the MEAN_POSTURE_JOINTS, whose twist no cue sets; the rest pose when not given)."""
    out: dict[int, np.ndarray] = {}
    for j, name in enumerate(SMPL_JOINT_NAMES):  # parents first
        if name not in src:
            continue
        s = src[name]
        local = lambda v: np.einsum("tji,tj->ti", world_rot[:, s], v)  # noqa: E731  world (T, 3) -> s's frame
        pairs = pairs_for(name, src, aim)
        hinge = hinges.get(HINGED_BONES.get(name, HINGE_CARRIED.get(name, "")))
        leaf = _leaf_directions(name, s, j, skeleton, local, world_pos, src) if not pairs else []
        directions = len(pairs) + len(leaf)
        carried = (
            None
            if directions >= 2 or (pairs and hinge is not None)
            else _carried_from_parent(j, s, world_rot, src, out, mean_posture)
        )
        eyes = None if skeleton is None or name != "head" or carried is None else skeleton.eyes(s)
        if eyes is not None and not pairs:  # the eyes set the head's left-right axis
            lateral = _unit(skeleton.offsets[eyes[0]] - skeleton.offsets[eyes[1]])
            lateral = lateral if np.dot(lateral, carried @ LEFT) >= 0 else -lateral
            # and its pitch, which no joint shows, the world's up when the neck is mostly upright:
            # a clip's mean head is upright (4 deg on CMU's Daz rigs; carried from the neck, its
            # pitch was 9 deg off)
            parent = SMPL_JOINT_NAMES[SMPL_PARENTS[j]]
            up = None if parent not in src else _mean_world_up(local, world_pos[:, s] - world_pos[:, src[parent]])
            out[j] = (
                rotation_between(carried @ LEFT, lateral) @ carried
                if up is None
                else _frame_alignment(LEFT, UP, lateral, up)
            )
            continue
        directions_of = lambda pair: _directions(j, pair, skeleton, local, world_pos, rest_joints, mean_posture)  # noqa: E731
        if len(pairs) >= 2:
            smpl_dirs, own_dirs = zip(*(directions_of(pair) for pair in pairs))
            out[j] = kabsch(np.array(smpl_dirs), np.array(own_dirs))
        elif pairs or leaf:
            if pairs:
                bone_smpl, bone_own = directions_of(pairs[0])
            else:
                bone_smpl, bone_own = leaf[0]
            knuckles = _knuckle_line(name, skeleton, world_rot, src)
            if hinge is not None and pairs:
                axis_world, axis_smpl = hinge
                out[j] = _frame_alignment(bone_smpl, axis_smpl, bone_own, mean_direction(local(axis_world)))
            elif knuckles is not None:  # a T-pose's palm faces down: the knuckles run forward
                out[j] = _frame_alignment(bone_smpl, KNUCKLES, bone_own, mean_direction(local(knuckles)))
            elif carried is not None:
                out[j] = rotation_between(carried @ bone_smpl, bone_own) @ carried
            else:
                raise InputError(
                    f"cannot infer the rest alignment of SMPL {name}: it needs two directions "
                    "(map both hips or both shoulders)",
                    path,
                )
        else:
            out[j] = np.eye(3) if carried is None else carried
    return out


def _knuckle_line(
    name: str, skeleton: Skeleton | None, world_rot: np.ndarray, src: dict[str, int]
) -> np.ndarray | None:
    """The knuckle line (T, 3) in world coordinates for SMPL joint `name` (KNUCKLE_JOINTS),
    if the rig's hand has the finger joints that give it."""
    holder = KNUCKLE_JOINTS.get(name)
    if skeleton is None or holder not in src:
        return None
    line = skeleton.knuckles(src[holder])
    return None if line is None else np.einsum("tij,j->ti", world_rot[:, src[holder]], line)


def _directions(
    j: int,
    pair: Pair,
    skeleton: Skeleton | None,
    local,
    world_pos: np.ndarray,
    rest_joints: np.ndarray,
    mean_posture: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """(SMPL direction, own direction) of one pair of SMPL joint j, in j's frame and in its
    source joint's. The own direction is the chain's first segment where the skeleton gives
    one (a straight T-pose chain: SMPL's rest direction); else, for the pelvis's "up" in a clip
    that is mostly upright (`UPRIGHT_DEG`), the world's up (a clip's mean pelvis is upright:
    5 deg on CMU's ASF rig, where the trunk's mean direction was 14 deg off); else the clip's
    mean, and a mean over a chain that bends at joints in between holds the clip's mean posture
    of those joints, so SMPL's side is then the rest chain posed in the training mean posture
    (`mean_posture_position`)."""
    _, a, b, sa, sb = pair
    first = None if skeleton is None else skeleton.first_segment(sa, sb)
    if first is not None:
        return _unit(rest_joints[b] - rest_joints[a]), _unit(first)
    chain = world_pos[:, sb] - world_pos[:, sa]
    up = _mean_world_up(local, chain) if SMPL_JOINT_NAMES[a] == "pelvis" else None
    if up is not None:
        return UP, up
    own = _unit(local(chain).mean(0))
    if mean_posture is None:
        return _unit(rest_joints[b] - rest_joints[a]), own
    smpl = mean_posture_position(b, j, rest_joints, mean_posture) - mean_posture_position(
        a, j, rest_joints, mean_posture
    )
    return _unit(smpl), own


def _mean_world_up(local, chain: np.ndarray) -> np.ndarray | None:
    """The world's up in a joint's own frame (`local`: world (T, 3) -> its frame), averaged over
    the clip, when the chain above the joint (T, 3) is mostly upright (`UPRIGHT_DEG`); else None."""
    if np.median(angle_between(chain, UP[None])) > UPRIGHT_DEG:
        return None
    return mean_direction(local(np.broadcast_to(UP, chain.shape)))


def mean_posture_position(joint: int, frame: int, rest_joints: np.ndarray, mean_posture: np.ndarray) -> np.ndarray:
    """SMPL joint `joint`'s position relative to its ancestor `frame`, in `frame`'s own frame,
    when the MEAN_POSTURE_JOINTS between them hold `mean_posture` (24, 3, 3) and every other
    joint the rest pose."""
    chain = [joint]
    while chain[-1] != frame:
        if chain[-1] < 0:
            raise ValueError(f"SMPL joint {frame} is not an ancestor of {joint}")
        chain.append(SMPL_PARENTS[chain[-1]])
    rotation, position = np.eye(3), np.zeros(3)
    for parent, child in zip(chain[::-1], chain[-2::-1]):  # from `frame` down to `joint`
        if parent != frame and SMPL_JOINT_NAMES[parent] in MEAN_POSTURE_JOINTS:
            rotation = rotation @ mean_posture[parent]
        position = position + rotation @ (rest_joints[child] - rest_joints[parent])
    return position


def _leaf_directions(name, s, j, skeleton, local, world_pos, src) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (SMPL T-pose direction, own direction) pair of an SMPL end joint from the rig's
    offsets: its only child, when that continues the chain; [] otherwise."""
    if skeleton is None or name not in LEAF_AXES:
        return []
    parent = SMPL_PARENTS[j]
    while parent >= 0 and SMPL_JOINT_NAMES[parent] not in src:
        parent = SMPL_PARENTS[parent]
    if parent < 0:  # nothing mapped above it: no bone to continue
        return []
    incoming = local(world_pos[:, s] - world_pos[:, src[SMPL_JOINT_NAMES[parent]]]).mean(0)
    child = skeleton.only_child(s)
    # only a child that continues the chain (in the clip's mean posture)
    if child is None or angle_between(_unit(child)[None], _unit(incoming)[None])[0] > MAX_LEAF_TURN:
        return []
    return [(LEAF_AXES[name], _unit(child))]


def tpose_deviation(pos: np.ndarray, src: dict[str, int]) -> dict[str, float]:
    """How far a pose (J, 3 world positions, Y up) is from a T-pose, per limb, in degrees:
    legs against straight down, upper arms and forearms against the body's left-right axis
    (outwards), the trunk against up. Limbs that are not mapped are left out."""
    out = {}
    lateral = None
    for right, left in (("right_hip", "left_hip"), ("right_shoulder", "left_shoulder")):
        if right in src and left in src:
            lateral = pos[src[left]] - pos[src[right]]
            lateral = _unit(lateral - lateral[1] * np.array([0.0, 1.0, 0.0]))
            break
    down, up = np.array([0.0, -1.0, 0.0]), np.array([0.0, 1.0, 0.0])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for a, b, target in (
            (f"{side}_hip", f"{side}_knee", down),
            (f"{side}_knee", f"{side}_ankle", down),
            (f"{side}_shoulder", f"{side}_elbow", None),
            (f"{side}_elbow", f"{side}_wrist", None),
        ):
            if a in src and b in src and (target is not None or lateral is not None):
                target = sign * lateral if target is None else target
                out[f"{a}->{b}"] = float(angle_between(pos[src[b]] - pos[src[a]], target))
    if "pelvis" in src and "neck" in src:
        out["pelvis->neck"] = float(angle_between(pos[src["neck"]] - pos[src["pelvis"]], up))
    return out


# A reference pose is taken as a T-pose when every leg bone is within this of vertical, the
# trunk within this of up, and every arm bone within ARM_LIMIT of horizontal (A-poses too).
LEG_LIMIT_DEG, ARM_LIMIT_DEG = 30.0, 55.0


def looks_like_tpose(pos: np.ndarray, src: dict[str, int]) -> tuple[bool, str]:
    """(whether the pose is a T- or A-pose, the worst limb as words)."""
    deviation = tpose_deviation(pos, src)
    if not deviation:
        return False, "no limbs mapped"
    limit = {k: ARM_LIMIT_DEG if ("shoulder" in k or "elbow" in k) else LEG_LIMIT_DEG for k in deviation}
    worst = max(deviation, key=lambda k: deviation[k] / limit[k])
    return deviation[worst] <= limit[worst], f"{worst} {deviation[worst]:.0f} deg off (limit {limit[worst]:.0f})"


def hinge_axes(world_rot, world_pos, src) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], list[str]]:
    """Per hinge joint name: (the hinge axis in world coordinates per frame (T, 3), SMPL's)."""
    out, notes = {}, []
    for hinge, ((upper, mid, end), axis_smpl) in HINGES.items():
        if not all(n in src for n in (upper, mid, end)):
            continue
        first = world_pos[:, src[mid]] - world_pos[:, src[upper]]
        second = world_pos[:, src[end]] - world_pos[:, src[mid]]
        cross = np.cross(_unit(first), _unit(second))  # along the hinge, |.| = sin(bend)
        if np.linalg.norm(cross, axis=-1).mean() < MIN_MEAN_BEND_SIN:
            notes.append(f"{hinge} hardly bends in this clip: its limb's twist is carried over from the parent")
            continue
        # Sum in the upper bone's frame (weighting by the bend), back to world per frame: the
        # hinge is fixed there, while the lower bone's frame also turns about its own axis
        # (the forearm's pronation).
        rot = world_rot[:, src[upper]]
        axis_own = _unit(np.einsum("tji,tj->i", rot, cross))
        out[hinge] = (np.einsum("tij,j->ti", rot, axis_own), axis_smpl)
    return out, notes


def hinged_bones(hinges: dict, src: dict[str, int]) -> list[str]:
    """The SMPL joints whose twist the clip's hinges (`hinge_axes`) set: the knees' and elbows'
    limbs and the ankles."""
    bones = HINGED_BONES | HINGE_CARRIED
    return [name for name, hinge in bones.items() if name in src and hinge in hinges]


def with_hinge_twist(
    posed: dict[int, np.ndarray],
    inferred: dict[int, np.ndarray],
    hinged: list[str],
    ref_rot: np.ndarray,
    src: dict[str, int],
) -> dict[int, np.ndarray]:
    """The reference pose's alignments `posed` with the `hinged` joints' taken from the clip
    (`inferred`), and the joints that turn with them (`TURNS_WITH_PARENT`) turned by their
    parent's change in the reference pose (world rotations `ref_rot` (J, 3, 3)), so that their
    local rotation there is kept."""
    out = {j: inferred[j] if SMPL_JOINT_NAMES[j] in hinged else c for j, c in posed.items()}
    for child, parent in TURNS_WITH_PARENT.items():
        j, p = SMPL_INDEX[child], SMPL_INDEX[parent]
        if parent in hinged and j in posed:
            between = ref_rot[src[parent]].T @ ref_rot[src[child]]  # the child in its parent's frame
            out[j] = between.T @ out[p] @ posed[p].T @ between @ posed[j]
    return out


def _carried_from_parent(
    j: int,
    s: int,
    world_rot: np.ndarray,
    src: dict[str, int],
    done: dict[int, np.ndarray],
    mean_posture: np.ndarray | None = None,
) -> np.ndarray | None:
    """The parent's alignment carried into s's frame by their mean relative rotation, so the
    clip's mean SMPL local rotation of j is `mean_posture[j]` (the identity when not given)."""
    parent = SMPL_PARENTS[j]
    while parent >= 0 and SMPL_JOINT_NAMES[parent] not in src:
        parent = SMPL_PARENTS[parent]
    if parent < 0:
        return None
    sp = src[SMPL_JOINT_NAMES[parent]]
    relative = mean_rotation(np.swapaxes(world_rot[:, s], -1, -2) @ world_rot[:, sp])
    if mean_posture is None or parent != SMPL_PARENTS[j] or SMPL_JOINT_NAMES[j] not in MEAN_POSTURE_JOINTS:
        return relative @ done[parent]
    # C_j = mean(W_s^T W_p) C_p M_j makes mean(C_p^T W_p^T W_s C_j) = M_j
    return relative @ done[parent] @ mean_posture[j]


@lru_cache(maxsize=1)
def packaged_mean_posture() -> np.ndarray:
    """SMPL local rotations (24, 3, 3) CMU's training motions hold on average (chordal mean
    over every frame of the train-split trials imported on their T-pose; written by
    scripts/fit_mean_posture.py), shipped with h4d."""
    from h4d.io import load_npz
    from h4d.paths import packaged

    rotations = load_npz(packaged("motion", "assets", "mean_posture.npz"), "mean posture", ("rotations",))["rotations"]
    if rotations.shape != (len(SMPL_JOINT_NAMES), 3, 3) or not np.isfinite(rotations).all():
        raise InputError(
            f"the packaged mean posture must be finite ({len(SMPL_JOINT_NAMES)}, 3, 3), got {rotations.shape}"
        )
    rotations.setflags(write=False)  # one cached array for every import
    return rotations


def mean_rotation(rotations: np.ndarray) -> np.ndarray:
    """Robust chordal mean of rotations (T, 3, 3): the rotation nearest their average, then
    again over the frames within TRIM_DEG of it (source glitches flip joints by 180 deg)."""

    def chordal(r):
        u, _, vt = np.linalg.svd(r.mean(0))
        return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt

    mean = chordal(rotations)
    for _ in range(2):
        near = rotation_angle(np.swapaxes(rotations, -1, -2) @ mean) <= TRIM_DEG
        if near.sum() >= max(1, len(rotations) // 5):
            mean = chordal(rotations[near])
    return mean


def mean_direction(vectors: np.ndarray) -> np.ndarray:
    """Robust mean direction of vectors (T, 3), trimmed like `mean_rotation`."""
    units = _unit(vectors)
    mean = _unit(units.mean(0))
    for _ in range(2):
        near = angle_between(units, mean[None]) <= TRIM_DEG
        if near.sum() >= max(1, len(units) // 5):
            mean = _unit(units[near].mean(0))
    return mean


TRIM_DEG = 60.0


def _frame_alignment(a_smpl, b_smpl, a_own, b_own) -> np.ndarray:
    """The rotation taking a_smpl exactly onto a_own and b_smpl as near b_own as that allows."""

    def frame(a, b):
        b = _unit(b - np.dot(b, a) * a)
        return np.stack([a, b, np.cross(a, b)], axis=1)

    return frame(a_own, b_own) @ frame(a_smpl, b_smpl).T


def _direction_pairs(name, src, aim, ref_pos, rest_joints, names, path) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for label, a, b, sa, sb in pairs_for(name, src, aim):
        d_ref = ref_pos[sb] - ref_pos[sa]
        if np.linalg.norm(d_ref) < 1e-6:
            raise InputError(f"source joints {names[sa]!r} and {names[sb]!r} coincide; cannot aim SMPL {label}", path)
        out.append((rest_joints[b] - rest_joints[a], d_ref))
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
