"""The paper's vision system: a camera pose estimator for the nine exteroceptive points.

* :mod:`~lerobot_roman.vision.cameras`: the lab's two orthographic cameras as measuring instruments (projection,
  visibility from a segmentation render, fusing the two views);
* :mod:`~lerobot_roman.vision.dataset`: frames rendered along oracle episodes as a LeRobotDataset with the true
  points, pixels and visibility (``lerobot-roman vision-data``);
* :mod:`~lerobot_roman.vision.estimator`: the network (one small CNN per camera: heatmap soft-argmax + visibility);
* :mod:`~lerobot_roman.vision.train`: training (``lerobot-roman vision-train``) and the pose-error evaluation
  (``lerobot-roman vision-eval``);
* :mod:`~lerobot_roman.vision.calibrate`: a confidence head fitted to whether each camera's estimate is right
  (``lerobot-roman vision-calibrate``);
* :mod:`~lerobot_roman.vision.observer`: frames -> points at run time, the last known position held where no
  camera sees a point; the lab's ``exteroception="vision"`` mode runs it on every decision;
* :mod:`~lerobot_roman.vision.viz`: a Rerun view of frames with predicted and true points.
"""
