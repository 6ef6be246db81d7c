# The part-based encoder (beyond the paper; issue 6's per-point supervision), on the CPU
# budget of `cpu` and the shipped model's per-frame PointNet widths (hidden 64, pooled 256,
# feature 128). What it changes against `cpu`:
# - A per-point head on the per-frame PointNet (two layers of 128, with the frame's pooled
#   descriptor beside each point's features) predicts every input point's body part (24
#   SMPL parts, cross-entropy) and its position on the template body (mean distance, x5):
#   thousands of targets per frame instead of 24 rotations from one pooled descriptor.
# - The per-frame rotations are a part-wise Kabsch fit of those estimates (not
#   differentiated), times a learned residual rotation that starts at the identity; c_m is
#   projected from them as in `cpu`, and c_p is their frame 0 (no initial-pose PointNet).
# - With true per-point estimates the read-out reaches PVE 35.6 / MPJPE 39.3 mm on `val`
#   (scripts/part_fit_ceiling.py, docs/results/v0.1.0/part_fit_ceiling.json); docs/notes/results-h4d-cpu-v1.md
#   "A part-based encoder" has what the trained head reaches.
# Train it in three stages: stage 0 trains the per-frame PointNet and the per-point head
# alone on 4 frames of each window (nothing decoded; ~9 windows/s on one core here, against
# 1.2-1.5 for the same terms on whole windows: as many frames per second, from 7x the windows),
# then stage 1 (`--warm-start` from stage 0's best.pt) and stage 2 (`--init`) as for `cpu`.
# A `cpu` checkpoint warm-starts stage 0 (`--warm-start`; the head and the residual start fresh).
body: open-smpl
model:
  num_frames: 30
  aux_dim: 128
  encoder: {spatial_hidden: 32, spatial_blocks: 5, frame_hidden: 64, frame_layers: 3, frame_feature: 128,
            frame_pool_width: 256, gru_hidden: 128, gru_layers: 2, pose_head: rot6d,
            frame_pose_head: true, motion_from_frames: true,
            part_head: true, part_head_hidden: 128, part_head_layers: 2, part_head_global: true,
            pose_from_frames: true}
  motion_comp: {gru_hidden: 128, gru_layers: 2}
  shape_comp: {gru_hidden: 128, gru_layers: 2, latent_dim: 64, coarse_channels: 32,
               block_widths: [128, 128, 64, 64, 32, 32, 32, 32], num_levels: 4, norm_groups: 8}
  stage1_loss: {shape: 0.1, lmm_vertices: 1.0, motion_vertices: 0.0, offsets: 0.0,
                rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0,
                frame_rotations: 0.5, point_parts: 1.0, point_canonical: 5.0}
  stage2_loss: {shape: 0.1, lmm_vertices: 0.0, motion_vertices: 1.0, offsets: 30.0,
                rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0,
                frame_rotations: 0.5, point_parts: 1.0, point_canonical: 5.0}
data: {n_points: 1024, seed: 0}
lmm: {variance_rot: 0.95, variance_body: 0.95, whiten: true, root_relative: true}
train:
  stage0: {batch_size: 32, frames_per_window: 4, lr: 1.0e-3, lr_decayed: 3.0e-4, lr_decay_step: 3000, steps_per_batch: 1,
           max_minutes: 75}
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
