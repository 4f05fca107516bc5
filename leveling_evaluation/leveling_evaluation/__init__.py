"""Evaluating controllers offline: the lockstep runner, bag replay and the paper's experiments."""
