"""Training: the settings, the trainer and the ablations."""
