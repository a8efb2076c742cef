# Issue 25, item 3: more Sobol samples under the 0.9 / 0.2 sensor model on the seed-0 maps, after
# the same comparison on the trainer's maps (../remedy/samples.yaml): DA / GP / SVR with 20 and
# 40 samples, the starts and seeds of ../sensor_hit0.9_miss0.2.yaml (its 10-sample and dense rows
# are the references), the trainer's hyperparameters for that sensor. Nothing was tuned here.
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, svr]
samples: [20, 40]
trials: 50
seed: 0
max_steps: 3000
batch_size: 50
oracle_trials: 10
hyperparameters: ../hyperparameters_hit0.9_miss0.2.json
info_threshold: 1.0
entropy_fraction: 0.9
prob_hit: 0.9
prob_miss: 0.2
