# Issue 16: a sensor with a 270-degree field of view (270 beams, 1 degree apart, 1 m range) on the
# paper's two maps, exploring over (x, y, theta) with 8 headings per cell (rotating in place is
# an action). DA / GP / SVR with 10 and 20 Sobol samples over (x, y, theta), 50 trials per case
# from the paper protocol's seeded starts (the first 50 of paper.yaml's), heading 0 at the
# start. Hyperparameters from the trainer on its own maps (generator seeds >= 10000) with the
# same sensor: `torch-explore fit --out experiments/hyperparameters_fov270.json --fov 270
# --beams 270 --headings 8`. Nothing was tuned on these maps.
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, svr]
samples: [10, 20]
trials: 50
seed: 0
max_steps: 3000
batch_size: 50
oracle_trials: 0
hyperparameters: hyperparameters_fov270.json
info_threshold: 1.0
entropy_fraction: 0.9
fov_degrees: 270
num_beams: 270
headings: 8
