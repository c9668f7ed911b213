"""Optimisation: study files, design spaces, objectives, the pymoo problem, NSGA-II with
checkpoints, Pareto sets, full-factorial sweeps and running the optimisations of a study."""
