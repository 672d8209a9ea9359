"""A trial of one change to the vision observer, run through ``benchmarks/vision_trace.py``: a point that no camera
has yet counted this episode takes the cameras' current estimate at every decision, instead of the checkpoint's
prior (its median training position) until it is first counted.

    python benchmarks/vision_unseen_trial.py --policy.path CKPT --vision-checkpoint DIR --task S2 --seeds 100000

The arguments are ``vision_trace.py``'s. Why: in S2 the vial stands in the rack from the start and, small there,
is never counted, so the prior (where the training frames saw it: in the box in the drawer) held it 58 cm off for
the whole episode, and the push expert, whose slice holds the vial, never pushed.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np


def main() -> None:
    from lerobot_roman.vision import observer

    held = observer.VisionObserver.__call__

    def call(self, frames):
        first = self._last is None
        _, seen = held(self, frames)
        n = seen.shape[0]
        if first:
            self._counted = np.zeros(n, bool)
        self._counted |= seen.any(axis=1)
        guess = self.guess(self.last_estimate[0])
        self._last[~self._counted] = guess[~self._counted]
        return self._last.reshape(-1).copy(), seen

    observer.VisionObserver.__call__ = call
    sys.argv = ["vision_trace.py", *sys.argv[1:]]
    runpy.run_path(str(Path(__file__).with_name("vision_trace.py")), run_name="__main__")


if __name__ == "__main__":
    main()
