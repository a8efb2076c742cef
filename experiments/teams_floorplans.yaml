# teams.yaml's cases on the eight packaged dungeon floor plans (32 x 24 m), 4 trials per plan,
# at most 3000 rounds. Not run yet (about an hour of a 2-core VM; see REPORT.md).
maps: [train_1, train_2, train_3, train_4, train_5, train_6, train_7, train_8]
map_seed: 0
strategies: [gp, da]
samples: 10
robots: [1, 2, 4]
coordinations: [sequential, independent, frontier-assign]
starts: [near, far]
trials: 4
seed: 0
max_steps: 3000
batch_size: 4
