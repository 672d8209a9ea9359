"""The warm launcher of `lerobot-roman run`: `python -m` commands forked from a process that preloaded them."""

from __future__ import annotations

import sys

import pytest

from lerobot_roman.training import warm


def test_python_module_parsing():
    assert warm.python_module([sys.executable, "-m", "lerobot_roman.cli", "run", "--quick"]) == (
        "lerobot_roman.cli", ["run", "--quick"])
    assert warm.python_module([sys.executable, "-c", "print(1)"]) is None
    assert warm.python_module(["lerobot-train", "--steps=1"]) is None
    with pytest.raises(ValueError, match="not a .* -m <module>"):
        warm.WarmLauncher().start(["echo", "hi"], "unused.log")


def test_children_run_the_module_as_main_with_argv_env_and_exit_code(tmp_path):
    launcher = warm.WarmLauncher({"LEROBOT_ROMAN_WARM_TEST": "yes", "PATH": "/usr/bin:/bin"})
    ok, bad = tmp_path / "ok.log", tmp_path / "bad.log"
    probe = [sys.executable, "-m", "warm_probe"]  # tests/warm_probe.py (tests/ is on sys.path under pytest)
    p_ok, p_bad = launcher.start([*probe, "0"], ok), launcher.start([*probe, "3"], bad)
    assert p_ok.wait(60) == 0 and p_bad.wait(60) == 3
    assert p_ok.poll() == 0
    out = ok.read_text()
    assert "__main__ ['0'] yes" in out and "to stderr" in out
    broken = launcher.start([*probe, "x"], tmp_path / "x.log")
    assert broken.wait(60) == 1  # int('x') raised: the traceback is in the log, the exit code is 1
    assert "ValueError" in (tmp_path / "x.log").read_text()
