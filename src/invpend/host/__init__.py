"""What touches the host: atomic file writes, XLA's flags, the record of the machine a run ran on."""
