"""Stage one: what the user designed. The plant model, the gains, the limits and
scaling (model), reading them from TOML and flags (config), the backward-Euler
discretisation and the law's coefficients (discretise), and the target profiles."""
