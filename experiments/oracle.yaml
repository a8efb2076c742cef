# Beyond the paper: the dense strategy (choose by the exact MI of every action) as an upper
# reference, on the same starts as paper.yaml.
maps: [maze, unstructured]
map_seed: 0
strategies: [dense]
samples: [10]
trials: 100
seed: 0
max_steps: 1000
batch_size: 100
oracle_trials: 10
