"""Real motion in: readers (CMU ASF/AMC, BVH, AMASS, CAPE), retargeting to SMPL's 24 joints,
resampling, verification and CMU download."""

from h4d.motion.clips import Clip, CmuTrial, cmu_trials, import_motion, load_clip, read_motion, resolve_data_root
from h4d.motion.source import SourceMotion

__all__ = [
    "Clip",
    "CmuTrial",
    "SourceMotion",
    "cmu_trials",
    "import_motion",
    "load_clip",
    "read_motion",
    "resolve_data_root",
]
