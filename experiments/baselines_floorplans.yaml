# The baselines of baselines.yaml on the eight floor plans (issue 14): 4 trials per plan, 32
# per strategy (trial 0 from each plan's marker).
#
# Real floor plans as a third map family (issue 12): the eight DRL dungeon plans of the Robust
# Field Autonomy Lab's exploration data set (../shared/maps/dungeon, BSD-3), loaded as a new user
# would, with the library's image loader: 0.05 m per pixel (640 x 480 px = 32 x 24 m), pixel 127
# obstacle and 195 free (both classified by thresholds 0.45), the yellow 16 x 16 block the start
# of trial 0; the other trials start at seeded random free cells. The paper's sensor (1 m range,
# 360 beams) and action radius (0.5 m); hyperparameters from the trainer's maps only (the
# packaged file). Nothing here was tuned on these plans.
map_files:
  train_1: {image: ../../shared/maps/dungeon/train_1.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_2: {image: ../../shared/maps/dungeon/train_2.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_3: {image: ../../shared/maps/dungeon/train_3.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_4: {image: ../../shared/maps/dungeon/train_4.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_5: {image: ../../shared/maps/dungeon/train_5.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_6: {image: ../../shared/maps/dungeon/train_6.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_7: {image: ../../shared/maps/dungeon/train_7.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
  train_8: {image: ../../shared/maps/dungeon/train_8.png, resolution: 0.05, occupied_thresh: 0.45, free_thresh: 0.45, start_color: [255, 216, 0]}
maps: [train_1, train_2, train_3, train_4, train_5, train_6, train_7, train_8]
marker_start: true
strategies: [da, gp, svr, gp-ucb, bki, bki-ucb, random, frontier, gp+frontier]
samples: [10]
trials: 4
seed: 0
max_steps: 3000          # plans of ~32 x 24 m need 600-900 steps at the paper's 1 m range
batch_size: 4
oracle_trials: 0
hyperparameters: null
info_threshold: 1.0
entropy_fraction: 0.9
