# CPU training (2 shared cores, ~45 minutes for both stages) on the full open-smpl body.
# Changes against paper.yaml, and why:
# - 1024 input points per frame instead of 8192: the PointNets' cost is linear in N, and
#   drawing 30 x 8192 points per window alone takes ~0.2 s here; 1024 still cover the body.
# - About a quarter of the widths (PointNets h = 32, GRUs hidden 128, offset decoder
#   128..32 channels, 8 GroupNorm groups): the same structure with ~15x fewer FLOPs.
# - Stage 2 decodes and supervises the clothing offsets of 4 random frames per window and
#   step (`offset_frames`; Shape-Comp's GRU still runs over all 30 frames): the graph
#   decoder on all 30 frames of the 6890-vertex mesh took ~10 s of a 11 s step (batch 2).
#   Validation scores offsets on 4 evenly spaced frames; PVE / MPJPE use all 30 frames.
# - Batch 8 / 2 instead of 16 / 4, and Adam 1e-3 (stage 1) / 3e-4 (stage 2) instead of
#   1e-4: the budget allows ~1-2 thousand optimizer steps, not hundreds of thousands, and
#   the larger rate is what moves the model that far; it drops for the last part.
# - A budget instead of "until stopped": stage 1 stops after 15 minutes, stage 2 after 30
#   (an explicit --steps / --minutes replaces it); validation every 200 steps on 24 windows.
# - One torch thread: on this VM two threads made a step ~9x slower (7.7 s vs 0.8 s for a
#   stage-1 step), even at a load average of 1.6.
# Measured (1 thread, load ~1.5): stage 1 0.8-1.0 s/step (8 windows), stage 2 0.8 s/step
# (2 windows), i.e. ~1000 stage-1 and ~2000 stage-2 steps in the budget.
# The output is still the full open-smpl mesh (6890 vertices), the benchmark's body.
body: open-smpl
model:
  num_frames: 30
  aux_dim: 128
  encoder: {spatial_hidden: 32, spatial_blocks: 5, frame_hidden: 32, frame_layers: 3, frame_feature: 64,
            gru_hidden: 128, gru_layers: 2}
  motion_comp: {gru_hidden: 128, gru_layers: 2}
  shape_comp: {gru_hidden: 128, gru_layers: 2, latent_dim: 64, coarse_channels: 32,
               block_widths: [128, 128, 64, 64, 32, 32, 32, 32], num_levels: 4, norm_groups: 8}
data: {n_points: 1024, seed: 0}
lmm: {variance_rot: 0.9, variance_body: 0.9}
train:
  stage1: {batch_size: 8, lr: 1.0e-3, lr_decayed: 3.0e-4, lr_decay_step: 800, steps_per_batch: 5, max_minutes: 15}
  stage2: {batch_size: 2, lr: 3.0e-4, lr_decayed: 1.0e-4, lr_decay_step: 1500, steps_per_batch: 5,
           offset_frames: 4, max_minutes: 30}
  val_every: 200
  val_windows: 24
  val_batch: 4
  checkpoint_every: 50
  log_every: 10
  num_workers: 0
  threads: 1
  device: cpu
