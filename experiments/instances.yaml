# Table 1 across map instances (issue 25, item 1): the paper protocol's six cases on 10
# generated instances of each family (generator seeds 0-9; seed 0 is paper.yaml's map; the
# trainer's maps are seeds >= 10000), 20 trials per case and map, from seeded random starts
# shared by the cases of a map. The dense oracle strategy's cases: instances_dense.yaml.
maps: [maze@0, maze@1, maze@2, maze@3, maze@4, maze@5, maze@6, maze@7, maze@8, maze@9, unstructured@0,
  unstructured@1, unstructured@2, unstructured@3, unstructured@4, unstructured@5, unstructured@6, unstructured@7,
  unstructured@8, unstructured@9]
strategies: [da, gp, svr]
samples: [10, 20]
trials: 20
seed: 0
max_steps: 1000
batch_size: 20
oracle_trials: 0
hyperparameters: null
info_threshold: 1.0
entropy_fraction: 0.9
