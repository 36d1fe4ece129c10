"""Parts shared by the algorithm, its interventions and the population: replay buffers, the
per-step metrics, the monitor, the NaN guard, features extractors, network layers, the SAC
losses for one agent or K, logs that append, callback lists, keyword checks. Imports nothing
else of the package."""
