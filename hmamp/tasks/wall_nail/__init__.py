"""The wall nail: the same Gen3 and hammer drive a nail into a vertical board (picture hanging).

``scene.py`` adds the board and the nail to the arm's scene, ``env.py`` places the nail on the
board and reuses the hammer task's blows, ends and reward along the nail's horizontal axis,
``gym_env.py`` is its Gymnasium id ``hmamp/WallNail-v0``. docs/NEW_TASK.md walks through it."""
