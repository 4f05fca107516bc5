"""Learning the inverse model from data: the simulated manual session, pair extraction, the trainer CLI."""
