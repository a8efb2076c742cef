# A robot with a footprint (issue 27, item 3): the baselines' cases of the paper's strategies and
# of frontier exploration with a 0.15 m robot radius (a small base such as a TurtleBot's 0.105 m
# plus margin): actions, the cells their segments cross and frontier paths keep 0.15 m from
# believed obstacles. The same maps, starts, trials and settings as baselines.yaml, so each row
# compares with its point-robot row there. Nothing tuned.
maps: [maze, unstructured]
map_seed: 0
strategies: [da, gp, frontier, gp+frontier]
samples: [10]
trials: 30
seed: 0
max_steps: 1000
batch_size: 30
oracle_trials: 0
hyperparameters: null
info_threshold: 1.0
entropy_fraction: 0.9
robot_radius: 0.15
