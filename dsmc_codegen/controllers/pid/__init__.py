"""The PID baseline of eq. (31): float64 reference, fixed-point plan and integer
reference, C rendering, float bound."""
