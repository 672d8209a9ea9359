"""Demonstrations as LeRobotDatasets: the scripted lab demonstrator and the paper's original ML-Agents recordings.

Submodules are imported on demand; importing this package imports nothing else. ``generate`` writes the oracle's
demonstrations (``lerobot-roman demos``) from ``validation`` (argument checks), ``episodes`` (one recorded
episode), ``schedule`` (seeds and attempt order) and ``writing`` (LeRobotDataset writing, shared with the other
writers); ``mlagents`` converts an ML-Agents 0.15 ``.demo`` file.
"""
