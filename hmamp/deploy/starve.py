"""A policy that starves its loop: for the starvation test and ``benchmarks/deploy_sim.py --starve``.

Every ``every``-th evaluation loses ``seconds`` to other work (it sleeps, as the loop does when
another process holds the core), so that period's command leaves late and the robot's last one
runs out: what the robot then does, and the loop after it, must keep every limit.
"""

from __future__ import annotations

import time


class StarvedPolicy:
    """``policy`` (an :class:`hmamp.deploy.runtime.OnnxPolicy`), ``seconds`` late every ``every`` calls."""

    def __init__(self, policy, every: int, seconds: float) -> None:
        if every < 1 or seconds < 0:
            raise ValueError(f"every must be >= 1 and seconds >= 0, got {every}, {seconds}")
        self.policy, self.every, self.seconds, self.calls = policy, every, seconds, 0

    def __getattr__(self, name):
        return getattr(self.policy, name)

    def act(self, obs):
        self.calls += 1
        if self.calls % self.every == 0:
            time.sleep(self.seconds)
        return self.policy.act(obs)
