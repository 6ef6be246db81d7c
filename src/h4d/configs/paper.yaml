# The paper's training setup (REFERENCE.md "Training"), for GPUs: 8192 points per frame,
# the reference widths (PointNet h = 128, GRUs hidden 512, CAPE-style decoder 512..64),
# Adam 1e-4 -> 1e-5 after 200k iterations, batch 16 (stage 1) / 4 (stage 2), 5 optimizer
# steps per loaded batch, validation every 5000 steps. No stopping budget: the reference
# code trains until stopped (pass --steps / --minutes, or resume later).
body: open-smpl
model:
  num_frames: 30
  aux_dim: 128
  encoder: {spatial_hidden: 128, spatial_blocks: 5, frame_hidden: 128, frame_layers: 3, frame_feature: 128,
            gru_hidden: 512, gru_layers: 2}
  motion_comp: {gru_hidden: 512, gru_layers: 2}
  shape_comp: {gru_hidden: 512, gru_layers: 2, latent_dim: 128, coarse_channels: 64,
               block_widths: [512, 512, 256, 256, 128, 128, 64, 64], num_levels: 4, norm_groups: 32}
  stage1_loss: {shape: 1.0, lmm_vertices: 1.0, motion_vertices: 0.0, offsets: 0.0}
  stage2_loss: {shape: 1.0, lmm_vertices: 0.0, motion_vertices: 1.0, offsets: 30.0}
data: {n_points: 8192, seed: 0}
lmm: {variance_rot: 0.9, variance_body: 0.9}
train:
  stage1: {batch_size: 16, lr: 1.0e-4, lr_decayed: 1.0e-5, lr_decay_step: 200000, steps_per_batch: 5, offset_frames: 0}
  stage2: {batch_size: 4, lr: 1.0e-4, lr_decayed: 1.0e-5, lr_decay_step: 200000, steps_per_batch: 5, offset_frames: 0}
  val_every: 5000
  val_windows: 100
  val_batch: 4
  checkpoint_every: 1000
  log_every: 50
  num_workers: 4
  device: auto
