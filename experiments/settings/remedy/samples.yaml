# Issue 25, item 3, on the TRAINER's maps only (generator seeds >= 10000, never reported as
# results): which GP settings let regression take the dense oracle's room under the 0.9 / 0.2
# sensor model; experiments/choose_remedy.py takes the GP variant with the fewest steps
# here to the seed-0 maps. This file: more Sobol samples, DA / GP / SVR with 20 and 40, the
# trainer's hyperparameters for that sensor (../sensor_samples/ runs the same on the seed-0 maps).
maps: [maze@10000, maze@10001, maze@10002, unstructured@10000, unstructured@10001, unstructured@10002]
strategies: [da, gp, svr]
samples: [20, 40]
trials: 10
seed: 0
max_steps: 3000
batch_size: 10
oracle_trials: 0
hyperparameters: ../hyperparameters_hit0.9_miss0.2.json
info_threshold: 1.0
entropy_fraction: 0.9
prob_hit: 0.9
prob_miss: 0.2
