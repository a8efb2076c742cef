# Ablation (issue 12): the GP with the constant prior mean it had before eq. (4) was restored,
# i.e. the version-1 hyperparameter file (nu 1.5, lengthscale 1.08 m, mean 38 bits) that the
# library shipped until then; the same protocol as paper.yaml for the GP cases.
maps: [maze, unstructured]
map_seed: 0
strategies: [gp]
samples: [10, 20]
trials: 100
seed: 0
max_steps: 1000
batch_size: 100
oracle_trials: 0
hyperparameters: ../tests/data/hyperparameters_v1.json
info_threshold: 1.0
entropy_fraction: 0.9
