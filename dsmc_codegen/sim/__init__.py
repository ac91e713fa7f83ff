"""Stage six: plants, reference trajectories, metrics, the compiled controller in
physical units, and the paper's study with the number-format study."""
