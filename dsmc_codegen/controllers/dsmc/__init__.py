"""The discrete-time sliding mode controller of Xu (IET CTA 2013): float64 reference,
fixed-point plan and integer reference, C rendering, report, float bound."""
