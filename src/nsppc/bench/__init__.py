"""The benchmarks: PPC against the baselines, robustness under faults, step timing."""
