"""Section V, the experiments: worlds and settings registries, profiles, resumable runs and their records
(provenance by behaviour), groups and sweeps, the learnability map and its rule, the search, Table I, the claims and
their verdicts, the measurements behind the notebooks, figures and the command line."""
