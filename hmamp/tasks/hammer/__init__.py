"""The hammer task (SPEC 2-3): drive a nail standing in a wooden block on the table, one blow from
the home pose. ``env.py`` the task on the arm, ``rewards.py`` its reward, ``blows.py`` the blows the
head deals the nail, ``start_poses.py`` the reference starts, ``scripted.py`` a scripted strike,
``gym_env.py`` its Gymnasium forms (``hmamp/Hammer-v0``), ``bench.py`` its throughput."""
