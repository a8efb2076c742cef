# The dense oracle strategy (the exact most informative action every step) on instances.yaml's
# maps and starts (issue 25, item 1): what any surrogate could gain under this protocol.
maps: [maze@0, maze@1, maze@2, maze@3, maze@4, maze@5, maze@6, maze@7, maze@8, maze@9, unstructured@0,
  unstructured@1, unstructured@2, unstructured@3, unstructured@4, unstructured@5, unstructured@6, unstructured@7,
  unstructured@8, unstructured@9]
strategies: [dense]
samples: [10]
trials: 20
seed: 0
max_steps: 1000
batch_size: 20
oracle_trials: 0
hyperparameters: null
info_threshold: 1.0
entropy_fraction: 0.9
