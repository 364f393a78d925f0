"""Run folders: the configuration file, the loop between episodes, checkpoints, resume, sweeps of many runs."""
