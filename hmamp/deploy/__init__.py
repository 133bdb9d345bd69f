"""From a trained run to a robot: ONNX export, the safety layer, the 50 Hz loop, robot drivers.

``export`` writes ``policy.onnx`` and its JSON sidecar; ``runtime`` loads the pair with
onnxruntime alone; ``safety`` and ``watchdog`` stand between the policy and every robot;
``robot`` is the interface that ``sim_robot`` (MuJoCo in its own process) and ``kortex``
(Kinova's Kortex API) implement; ``loop`` is the real-time loop of ``hmamp deploy``.
"""
