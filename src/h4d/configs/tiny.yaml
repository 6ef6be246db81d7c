# For tests and smoke runs: seconds on a CPU. open-smpl-lite (1201 vertices), 64 points,
# widths of 8-16, a two-level offset decoder, two optimizer steps per batch.
body: open-smpl-lite
model:
  aux_dim: 16
  encoder: {spatial_hidden: 8, spatial_blocks: 2, frame_hidden: 8, frame_layers: 2, frame_feature: 16,
            gru_hidden: 16, gru_layers: 2}
  motion_comp: {gru_hidden: 16, gru_layers: 2}
  shape_comp: {gru_hidden: 16, gru_layers: 2, latent_dim: 16, pose_embed_hidden: 16, pose_embed_dim: 8,
               coarse_channels: 8, block_widths: [16, 8], num_levels: 2, norm_groups: 4}
data: {n_points: 64, seed: 0}
train:
  stage1: {batch_size: 2, lr: 1.0e-3, lr_decayed: 1.0e-4, lr_decay_step: 1000, steps_per_batch: 2}
  stage2: {batch_size: 2, lr: 1.0e-3, lr_decayed: 1.0e-4, lr_decay_step: 1000, steps_per_batch: 2, offset_frames: 4}
  val_every: 10
  val_windows: 4
  val_batch: 2
  checkpoint_every: 5
  log_every: 2
  num_workers: 0
  threads: 1
  device: cpu
