# The paper's protocol (Bai et al. 2015, Section 5.1): two maps, DA / GP / SVR with 10 and 20
# Sobol samples, 100 trials per case from seeded random free starts (the same starts and
# per-step Sobol streams in every case), hyperparameters from the trainer (the packaged file).
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, svr]
samples: [10, 20]
trials: 100
seed: 0
max_steps: 1000
batch_size: 100
oracle_trials: 10        # beyond the paper: the dense oracle at every step of 10 trials per case
hyperparameters: null    # null: the packaged torch_explore/data/hyperparameters.json
info_threshold: 1.0
entropy_fraction: 0.9
