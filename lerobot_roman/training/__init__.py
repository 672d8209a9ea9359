"""Training ROMAN's networks: behavioural cloning through ``lerobot-train`` (``bc``), then GAIL + PPO.

``lerobot-roman train-bc`` (:mod:`lerobot_roman.training.bc`) runs one ``lerobot-train`` per network, experts
first (one per skill dataset), then the gating network with the experts frozen, chaining the runs with
``--policy.init_from`` so that the last run's checkpoint holds all seven experts and the gating network.
"""
