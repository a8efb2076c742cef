# The field's baselines against the paper's strategies (issue 14), on the paper's two maps:
# frontier exploration (Yamauchi; explore_lite's cost), GP-UCB Bayesian optimisation (Bai et al.
# 2016), Bayesian kernel inference (BKIO-Exploration 2023) as regression and with UCB rounds, a
# random action, the paper's DA / GP / SVR, and the GP with the frontier fallback. 10 Sobol
# samples; 30 trials per map from the seeded starts of paper.yaml; documented defaults and the
# trainer's hyperparameters only (nothing tuned on these maps). The floor plans:
# baselines_floorplans.yaml.
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, svr, gp-ucb, bki, bki-ucb, random, frontier, gp+frontier]
samples: [10]
trials: 30
seed: 0
max_steps: 1000
batch_size: 30
oracle_trials: 0
hyperparameters: null
info_threshold: 1.0
entropy_fraction: 0.9
