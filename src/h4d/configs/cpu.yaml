# CPU training on one core of a 2-core machine, on the full open-smpl body. The network
# keeps the paper's structure at about a quarter of its widths; what it changes, and why:
# - 1024 input points per frame instead of 8192: the PointNets' cost is linear in N, and
#   drawing 30 x 8192 points per window alone takes ~0.2 s here; 1024 still cover the body.
# - About a quarter of the widths (PointNets h = 32, GRUs hidden 128, offset decoder
#   128..32 channels, 8 GroupNorm groups): the same structure with ~15x fewer FLOPs.
# - Direct supervision beyond the paper's vertex L1 (docs/notes/results-h4d-cpu-v1.md "why the first model
#   failed"): rotation matrices of every joint and of the root in every frame, the motion
#   code against the LMM projection of the ground truth, and shape as the rest-pose
#   surface sees it (the beta L2 is kept at a tenth).
# - A continuous initial-pose head (24 6D rotations -> c_p) and a random turn of every
#   window about the vertical axis, so headings all round the circle are seen.
# - A per-frame pose read-out on the shared per-frame PointNet, supervised with every
#   frame's rotations, and c_m = lmm.project(per-frame poses) + the motion GRU's residual:
#   the paper's GRU alone regressed a constant c_m here (RESULTS.md).
# - Stage 1 and the naked-body term of stage 2 supervise 1024 random vertices per step
#   (an unbiased estimate of the full-mesh L1; only those are skinned: 2x faster steps).
# - The LMM whitened (unit-variance coefficients) and root-relative (orientation deltas
#   log(R_0^T R_t), unchanged by a turn), at the variance threshold chosen from the
#   ceiling curve (docs/results/lmm_ceiling.json).
# - Stage 2 decodes and supervises the clothing offsets of 4 random frames per window and
#   step (`offset_frames`; Shape-Comp's GRU still runs over all 30 frames).
# - One optimizer step per loaded batch (the reference takes 5: with 2 cores, loading is
#   what limits the windows seen), the loader in one worker process, Adam 1e-3 / 3e-4.
# - Validation every 250 steps on the 100-window validation slice.
# - One torch thread per process: on this VM two threads made a step ~9x slower.
# The output is still the full open-smpl mesh (6890 vertices), the benchmark's body.
body: open-smpl
model:
  num_frames: 30
  aux_dim: 128
  encoder: {spatial_hidden: 32, spatial_blocks: 5, frame_hidden: 32, frame_layers: 3, frame_feature: 64,
            gru_hidden: 128, gru_layers: 2, pose_head: rot6d,
            frame_pose_head: true, motion_from_frames: true}
  motion_comp: {gru_hidden: 128, gru_layers: 2}
  shape_comp: {gru_hidden: 128, gru_layers: 2, latent_dim: 64, coarse_channels: 32,
               block_widths: [128, 128, 64, 64, 32, 32, 32, 32], num_levels: 4, norm_groups: 8}
  stage1_loss: {shape: 0.1, lmm_vertices: 1.0, motion_vertices: 0.0, offsets: 0.0,
                rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0,
                frame_rotations: 0.5}
  stage2_loss: {shape: 0.1, lmm_vertices: 0.0, motion_vertices: 1.0, offsets: 30.0,
                rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0,
                frame_rotations: 0.5}
data: {n_points: 1024, seed: 0}
lmm: {variance_rot: 0.95, variance_body: 0.95, whiten: true, root_relative: true}
train:
  stage1: {batch_size: 8, lr: 1.0e-3, lr_decayed: 3.0e-4, lr_decay_step: 4000, steps_per_batch: 1, max_minutes: 60,
           supervised_vertices: 1024}
  stage2: {batch_size: 4, lr: 3.0e-4, lr_decayed: 1.0e-4, lr_decay_step: 4000, steps_per_batch: 1,
           offset_frames: 4, supervised_vertices: 1024, max_minutes: 40, encoder_lr_scale: 0.5}
  augment_yaw: true
  val_every: 250
  val_windows: 100
  val_batch: 10
  checkpoint_every: 50
  log_every: 10
  num_workers: 1
  threads: 1
  device: cpu
