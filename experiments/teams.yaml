# Teams of robots sharing one map (issue 23), on the paper's two maps: k in {1, 2, 4} robots,
# each with GP or DA (10 Sobol samples), coordinated independently or sequentially (conditional
# MI), against the multi-robot frontier baseline (Hungarian frontier assignment); starts near
# each other (a team leaving from one place) and spread out; 20 trials per case. Documented
# defaults and the trainer's hyperparameters only: nothing tuned on these maps.
maps: [maze, unstructured]
map_seed: 0
strategies: [gp, da]
samples: 10
robots: [1, 2, 4]
coordinations: [sequential, independent, frontier-assign]
starts: [near, far]
trials: 20
seed: 0
max_steps: 1000
batch_size: 20
