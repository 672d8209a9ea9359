"""Where a recording goes: an .rrd file (the default, headless-safe), a native viewer, a web viewer, a screenshot.

Shared by ``lerobot-roman viz`` and ``lerobot-roman rollout``. Every check that can fail (unwritable path, no
display, no ``rerun`` executable) runs *before* any simulation or dataset work, and raises a ``ValueError`` that
names the problem and the fix (``lerobot_roman.cli.main`` turns it into exit code 2).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


def add_output_arguments(parser: argparse.ArgumentParser, default_rrd_help: str) -> None:
    g = parser.add_argument_group("output (default: an .rrd file, which needs no display)")
    g.add_argument("--rrd", type=Path, default=None, metavar="OUT.rrd",
                   help=f"write the recording to this file ({default_rrd_help}); open it with `rerun OUT.rrd`")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--spawn", action="store_true",
                      help="also open the native Rerun viewer (needs a display: DISPLAY or WAYLAND_DISPLAY)")
    mode.add_argument("--serve-web", action="store_true",
                      help="also serve the recording to a web browser (blocks until Ctrl-C)")
    g.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, help="HTTP port of --serve-web (default 9090)")
    g.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT,
                   help="gRPC port of --serve-web / --spawn (default 9876)")
    g.add_argument("--screenshot", type=Path, default=None, metavar="OUT.png",
                   help="also render a PNG of the final frame with a headless viewer (needs a Vulkan driver; on "
                        "Debian/Ubuntu: apt-get install mesa-vulkan-drivers)")


def rerun_executable() -> str:
    """Path of the ``rerun`` viewer executable (rerun-sdk installs it next to this Python), or a ValueError."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    found = shutil.which("rerun")
    if found:
        return found
    raise ValueError(
        "the `rerun` viewer executable was not found next to this Python or on PATH; it ships with rerun-sdk: "
        "pip install 'rerun-sdk>=0.33'"
    )


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_writable(path: Path, what: str = "--rrd") -> Path:
    """Make sure ``path`` (a file) can be written, creating its parent folders; returns the absolute path."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise ValueError(f"{what} {path} is a directory; give a file name such as {path / 'episode.rrd'}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot write {what} {path}: its folder cannot be created ({e.strerror or e}); "
                         f"choose another {what} path") from None
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
    except OSError as e:
        raise ValueError(f"cannot write {what} {path}: {e.strerror or e}; choose another {what} path") from None
    if not existed:
        path.unlink()
    return path.resolve()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class OutputPlan:
    """Validated output choices (see :func:`plan_output`)."""

    rrd: Path
    spawn: bool = False
    serve_web: bool = False
    web_port: int = DEFAULT_WEB_PORT
    grpc_port: int = DEFAULT_GRPC_PORT
    screenshot: Path | None = None
    rerun_exe: str | None = None


def plan_output(args: argparse.Namespace, default_rrd: Path) -> OutputPlan:
    """Check every output option up front (before the slow work)."""
    rrd = Path(args.rrd) if args.rrd is not None else default_rrd
    if rrd.suffix != ".rrd":
        raise ValueError(f"--rrd must name an .rrd file, got {rrd}")
    plan = OutputPlan(rrd=check_writable(rrd), spawn=bool(args.spawn), serve_web=bool(args.serve_web),
                      web_port=int(args.web_port), grpc_port=int(args.grpc_port))
    if plan.spawn and not has_display():
        raise ValueError(
            "--spawn needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set; drop --spawn to write "
            f"{plan.rrd} and open it with `rerun {plan.rrd.name}` on a machine with a screen, or use --serve-web "
            "and open the printed URL in a browser"
        )
    if args.screenshot is not None:
        if Path(args.screenshot).suffix.lower() != ".png":
            raise ValueError(f"--screenshot must name a .png file, got {args.screenshot}")
        plan.screenshot = check_writable(Path(args.screenshot), "--screenshot")
    if plan.spawn or plan.serve_web or plan.screenshot is not None:
        plan.rerun_exe = rerun_executable()
    return plan


def _wait_for_port(port: int, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise ValueError(f"the Rerun viewer did not open port {port} within {timeout_s:.0f} s; is another program "
                     "using it? choose another --grpc-port")


class HeadlessViewer:
    """A headless Rerun viewer (``rerun --headless``) that a recording streams into, for screenshots."""

    def __init__(self, rerun_exe: str, start_timeout_s: float = 30.0):
        from rerun.experimental import ViewerClient

        self.port = free_port()
        try:
            self.client = ViewerClient.spawn(headless=True, port=self.port, hide_welcome_screen=True,
                                             executable_path=rerun_exe)
        except Exception as e:  # the SDK raises RuntimeError/TimeoutError/OSError depending on the failure
            raise ValueError(
                f"the headless Rerun viewer did not start ({e}); it needs a Vulkan driver (Debian/Ubuntu: "
                "apt-get install mesa-vulkan-drivers); drop --screenshot to only write the .rrd"
            ) from None
        self.url = self.client.url

    def screenshot(self, png: Path, settle_s: float = 2.0, timeout_s: float = 60.0) -> Path:
        """Let the viewer ingest and lay out what it received, then save a PNG of the whole window."""
        time.sleep(settle_s)
        png = Path(png).resolve()
        before = png.stat().st_mtime_ns if png.exists() else None
        try:
            self.client.save_screenshot(str(png))
        except Exception as e:
            raise ValueError(
                f"the headless Rerun viewer could not take the screenshot ({e}); it needs a Vulkan driver "
                "(Debian/Ubuntu: apt-get install mesa-vulkan-drivers); drop --screenshot to only write the .rrd"
            ) from None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if png.exists() and png.stat().st_size > 0 and png.stat().st_mtime_ns != before:
                return png
            time.sleep(0.1)
        raise ValueError(f"the headless Rerun viewer did not write {png} within {timeout_s:.0f} s")

    def close(self) -> None:
        try:
            self.client.close()
        except Exception:  # already gone
            pass


def open_recording(application_id: str, recording_id: str, plan: OutputPlan, blueprint, flush_tick_s: float = 1.0):
    """A ``RecordingStream`` writing to ``plan.rrd`` (and streaming to a viewer when asked). Returns (rec, viewer).

    ``flush_tick_s``: how long logged rows are batched before being sent. Rerun's default (0.2 s) makes one small
    chunk per entity per flush; 1 s keeps a live rollout's file 3-4x smaller at a latency nobody watching a 10 Hz
    lab notices.
    """
    import datetime

    import rerun as rr

    batcher = rr.ChunkBatcherConfig.DEFAULT()
    batcher.flush_tick = datetime.timedelta(seconds=flush_tick_s)
    rec = rr.RecordingStream(application_id, recording_id=recording_id, batcher_config=batcher)
    viewer = None
    sinks = [rr.FileSink(str(plan.rrd))]
    if plan.screenshot is not None:
        viewer = HeadlessViewer(plan.rerun_exe)
        sinks.append(rr.GrpcSink(viewer.url))
    if plan.spawn:
        # the native viewer, started like rr.spawn() does (only reached when a display exists, see plan_output)
        subprocess.Popen([plan.rerun_exe, "--port", str(plan.grpc_port), "--expect-data-soon"],
                         start_new_session=True)
        _wait_for_port(plan.grpc_port)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{plan.grpc_port}/proxy"))
    rec.set_sinks(*sinks)
    rec.send_blueprint(blueprint, make_active=True, make_default=True)
    return rec, viewer


def finish(rec, viewer: HeadlessViewer | None, plan: OutputPlan) -> None:
    """Flush and close the recording, take the screenshot, then serve the file when --serve-web was given."""
    rec.flush()
    try:
        if viewer is not None:
            viewer.screenshot(plan.screenshot)
            print(f"screenshot: {plan.screenshot}")
    finally:
        rec.disconnect()
        if viewer is not None:
            viewer.close()
    print(f"wrote {plan.rrd} ({plan.rrd.stat().st_size / 1e6:.2f} MB); open it with: rerun {plan.rrd}")
    if plan.serve_web:
        serve_web(plan)


def serve_web(plan: OutputPlan) -> None:
    """Serve ``plan.rrd`` to web browsers (``rerun --serve-web``) until Ctrl-C."""
    url = (f"http://127.0.0.1:{plan.web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{plan.grpc_port}%2Fproxy")
    print(f"serving {plan.rrd.name} to the web viewer: open {url} (Ctrl-C to stop)", flush=True)
    cmd = [plan.rerun_exe, "--serve-web", "--web-viewer-port", str(plan.web_port), "--port", str(plan.grpc_port),
           str(plan.rrd)]
    proc = subprocess.Popen(cmd)
    try:
        proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        proc.wait(timeout=10)
