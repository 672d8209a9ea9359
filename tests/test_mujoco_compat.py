"""The lab on mujoco 3.8.x, the version ``lerobot[hilserl]`` pins (gym-hil requires mujoco<3.9).

``.ci/run`` unpacks a mujoco 3.8 wheel into a side folder and exports ``ROMAN_MUJOCO_ALT_PATH``; this test runs the
scripted demonstrator on two tasks with that mujoco first on the path (a subprocess, so this process keeps 4.x).
"""

import json
import os
import subprocess
import sys

import pytest

ALT = os.environ.get("ROMAN_MUJOCO_ALT_PATH")

CODE = """
import json, mujoco
from lerobot_roman.env import make_env
from lerobot_roman.env.oracle import play_episode
out = {"version": mujoco.__version__}
for task in ("pick_insert", "S2"):
    out[task] = play_episode(make_env(task, noise_cm=0.5), 5)["success"]
print(json.dumps(out))
"""


@pytest.mark.skipif(not ALT, reason="set ROMAN_MUJOCO_ALT_PATH to an unpacked mujoco 3.8 wheel (.ci/run does)")
def test_lab_runs_on_mujoco_3_8():
    env = {**os.environ, "PYTHONPATH": ALT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    res = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["version"].startswith("3.8"), out
    assert out["pick_insert"] and out["S2"], out
