"""A real rig, driven: the link\x27s protocol, the link, the supervisor, the real-time loop, an emulator of a rig."""
