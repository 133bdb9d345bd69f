"""HMAMP: human-style tool use for robot arms from Adversarial Motion Priors."""

__version__ = "0.1.0"
