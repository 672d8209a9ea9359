"""Demonstrations as LeRobotDatasets: the scripted lab demonstrator and the paper's original ML-Agents recordings.

Submodules are imported on demand (``lerobot_roman.datasets.mlagents`` converts an ML-Agents 0.15 ``.demo`` file);
importing this package imports nothing else.
"""
