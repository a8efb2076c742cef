# Issue 25, item 3: is the seed-0 unstructured map's result under the 0.9 / 0.2 sensor model (the
# oracle's room grows, GP 10 and SVR 10 do not take it) a property of the setting or of that one
# map? The trainer's own maps (remedy/) say regression takes part of the room there; this runs the
# four cases on instances.yaml's 10 unstructured instances (generator seeds 0-9; 0 is the map of
# ../sensor_hit0.9_miss0.2.yaml, whose first 20 starts these are), 20 trials each, with the
# trainer's hyperparameters for that sensor. Nothing was tuned on these maps.
maps: [unstructured@0, unstructured@1, unstructured@2, unstructured@3, unstructured@4,
  unstructured@5, unstructured@6, unstructured@7, unstructured@8, unstructured@9]
strategies: [da, gp, svr, dense]
samples: [10]
trials: 20
seed: 0
max_steps: 3000
batch_size: 20
oracle_trials: 0
hyperparameters: ../hyperparameters_hit0.9_miss0.2.json
info_threshold: 1.0
entropy_fraction: 0.9
prob_hit: 0.9
prob_miss: 0.2
