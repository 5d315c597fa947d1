"""In-process simulation: the closed loop (plant + estimate + controller + optional
allocation), reference trajectories for the paper's scenarios, metrics and the named
scenarios of docs/experiments.md."""
