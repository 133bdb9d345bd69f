"""The world: MJCF scene, batched MuJoCo HammerEnv, Gymnasium wrapper, rendering."""
