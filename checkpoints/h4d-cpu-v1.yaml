body: open-smpl
model:
  num_frames: 30
  shape_dim: 10
  pose_dim: 72
  aux_dim: 128
  motion_dim_without_lmm: 90
  encoder: {spatial_hidden: 32, spatial_blocks: 5, frame_hidden: 64, frame_layers: 5,
    frame_feature: 128, frame_pool_width: 256, frame_local_k: 0, gru_hidden: 128,
    gru_layers: 2, pose_head: rot6d, frame_pose_head: true, motion_from_frames: true,
    frame_smoothing: 0.0, part_head: false, part_head_hidden: 64, part_head_layers: 1,
    part_head_global: false, part_assignment: classifier, pose_from_frames: false}
  motion_comp: {gru_hidden: 128, gru_layers: 2}
  shape_comp:
    gru_hidden: 128
    gru_layers: 2
    latent_dim: 64
    pose_embed_hidden: 63
    pose_embed_dim: 32
    coarse_channels: 32
    block_widths: [128, 128, 64, 64, 32, 32, 32, 32]
    cheb_orders: [1, 2, 1]
    output_order: 2
    num_levels: 4
    norm_groups: 8
  stage1_loss: {shape: 0.1, lmm_vertices: 1.0, motion_vertices: 0.0, offsets: 0.0,
    rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0, frame_rotations: 0.5,
    point_parts: 0.0, point_canonical: 0.0}
  stage2_loss: {shape: 0.1, lmm_vertices: 0.0, motion_vertices: 1.0, offsets: 30.0,
    rotations: 0.5, root_rotation: 0.5, motion_code: 0.1, rest_vertices: 10.0, frame_rotations: 0.5,
    point_parts: 0.0, point_canonical: 0.0}
  use_lmm: true
  use_motion_comp: true
  temporal_encoder: gru
  use_shape_comp: true
  shape_comp_gru: true
data: {n_points: 1024, seed: 0}
lmm: {variance_rot: 0.95, variance_body: 0.95, whiten: true, root_relative: true}
train:
  stage0: {batch_size: 32, lr: 0.001, lr_decayed: 0.0003, lr_decay_step: 3000, steps_per_batch: 1,
    offset_frames: 0, supervised_vertices: 0, frames_per_window: 4, max_steps: null,
    max_minutes: null, encoder_lr_scale: 1.0, warmup_steps: 0}
  stage1: {batch_size: 8, lr: 0.0003, lr_decayed: 0.0001, lr_decay_step: 800, steps_per_batch: 1,
    offset_frames: 0, supervised_vertices: 1024, frames_per_window: 0, max_steps: null,
    max_minutes: 85.0, encoder_lr_scale: 1.0, warmup_steps: 0}
  stage2: {batch_size: 4, lr: 0.0002, lr_decayed: 0.0001, lr_decay_step: 4000, steps_per_batch: 1,
    offset_frames: 4, supervised_vertices: 1024, frames_per_window: 0, max_steps: null,
    max_minutes: 25.0, encoder_lr_scale: 0.5, warmup_steps: 0}
  val_every: 250
  val_windows: 100
  val_batch: 10
  checkpoint_every: 50
  log_every: 10
  num_workers: 1
  threads: 1
  grad_clip: 0.0
  augment_yaw: true
  seed: 0
  device: cpu
