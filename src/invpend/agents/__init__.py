"""DDPG and the paper's improved DDPG, in JAX: networks, replay pools, losses and updates."""
