# Issue 25, item 2: the paper's unstated settings, one at a time, on the seed-0 maps (paper.yaml's
# maps, the first 50 of its seeded starts and trial seeds), DA / GP / SVR with 10 Sobol samples
# and the dense oracle strategy; 10 trials per case also record the dense oracle's MI at every
# step (the surrogates' RMSE and regret); at most 3000 steps (paper.yaml: 1000), so that the
# higher entropy thresholds end by the threshold. Nothing was tuned on these maps.
# This file: the inverse sensor model 0.9 / 0.12 (clamp 0.12 / 0.97 as OctoMap's), hyperparameters from
# the trainer with that sensor on its own maps (generator seeds >= 10000):
# `torch-explore fit --out experiments/settings/hyperparameters_hit0.9_miss0.12.json --prob-hit 0.9 --prob-miss 0.12`
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, svr, dense]
samples: [10]
trials: 50
seed: 0
max_steps: 3000
batch_size: 50
oracle_trials: 10
hyperparameters: hyperparameters_hit0.9_miss0.12.json
info_threshold: 1.0
entropy_fraction: 0.9
prob_hit: 0.9
prob_miss: 0.12
