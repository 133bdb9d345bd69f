"""The methods HMAMP compares (SPEC 6), named once for the commands, the evaluation and the demo.

A module of its own so that ``hmamp --help`` lists them without importing the evaluation.
"""

LEARNED_METHODS = ("hmamp", "clone", "rl-noamp")  # each ships a policy in data/runs/<method>/
METHODS = (*LEARNED_METHODS, "dppcp")
