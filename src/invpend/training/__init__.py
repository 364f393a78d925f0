"""One seed's compiled learning: its configuration, the episode, presets and the validation suite."""
