"""Where a recording goes: an .rrd file (the default, headless-safe), a native viewer, a web viewer, a screenshot.

Shared by ``lerobot-roman viz`` and ``lerobot-roman rollout``. The option checks (unwritable path, no display,
no ``rerun`` executable, busy ports) run *before* any simulation or dataset work; viewer processes are started when
the recording opens. Failures raise a ``ValueError`` that names the problem and the fix (``lerobot_roman.cli.main``
turns it into exit code 2). Viewer processes started here are ended here, except the ``--spawn`` window, which
stays open like ``rerun FILE`` would.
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
NOTIFICATION_S = 7.0  # the viewer's start-up toasts ("Headless viewer running at ...") are gone by then


def add_output_arguments(parser: argparse.ArgumentParser, default_rrd_help: str) -> None:
    g = parser.add_argument_group("output (default: an .rrd file, which needs no display)")
    g.add_argument("--rrd", type=Path, default=None, metavar="OUT.rrd",
                   help=f"write the recording to this file ({default_rrd_help}); open it with `rerun OUT.rrd`")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--spawn", action="store_true",
                      help="also open the native Rerun viewer (needs a display: DISPLAY or WAYLAND_DISPLAY)")
    mode.add_argument("--serve-web", action="store_true",
                      help="also stream the recording to a web viewer while it is made, then keep serving it "
                           "until Ctrl-C")
    g.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, help="HTTP port of --serve-web (default 9090)")
    g.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT,
                   help="gRPC port of --serve-web / --spawn (default 9876)")
    g.add_argument("--bind", default="127.0.0.1",
                   help="address --serve-web listens on (default 127.0.0.1; 0.0.0.0 to reach it from other machines)")
    g.add_argument("--screenshot", type=Path, default=None, metavar="OUT.png",
                   help="also render a PNG of the final frame with a headless viewer (needs a Vulkan driver; on "
                        "Debian/Ubuntu: apt-get install mesa-vulkan-drivers)")


def rerun_executable() -> str:
    """Path of the Rerun viewer binary: ``$RERUN_CLI_PATH``, the one rerun-sdk ships, or ``rerun`` on PATH."""
    import importlib.util

    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.submodule_search_locations:
        binary = Path(list(spec.submodule_search_locations)[0]) / ("rerun.exe" if os.name == "nt" else "rerun")
        if binary.is_file() and os.access(binary, os.X_OK):
            return str(binary)
    for candidate in (Path(sys.executable).parent / "rerun", shutil.which("rerun")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    raise ValueError(
        "the Rerun viewer executable was not found (rerun-sdk ships it; reinstall it with pip install "
        "'rerun-sdk>=0.33', or point RERUN_CLI_PATH at a rerun binary)"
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


def port_free(port: int, host: str = "127.0.0.1") -> bool:
    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _terminate(proc: subprocess.Popen) -> None:
    """Stop a viewer process: terminate, then kill if it has not exited within 10 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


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
    bind: str = "127.0.0.1"


def plan_output(args: argparse.Namespace, default_rrd: Path) -> OutputPlan:
    """Check every output option up front (before the slow work)."""
    rrd = Path(args.rrd) if args.rrd is not None else default_rrd
    if rrd.suffix != ".rrd":
        raise ValueError(f"--rrd must name an .rrd file, got {rrd}")
    plan = OutputPlan(rrd=check_writable(rrd), spawn=bool(args.spawn), serve_web=bool(args.serve_web),
                      web_port=int(args.web_port), grpc_port=int(args.grpc_port), bind=str(args.bind))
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
    if plan.serve_web:
        for flag, port in (("--grpc-port", plan.grpc_port), ("--web-port", plan.web_port)):
            if not port_free(port, plan.bind):
                raise ValueError(f"--serve-web: port {port} ({flag}) is already in use on {plan.bind}; stop what "
                                 f"uses it or choose another {flag}")
    return plan


def _wait_for_port(port: int, proc: subprocess.Popen | None = None, timeout_s: float = 30.0) -> bool:
    """Wait until something listens on ``port``; False if ``proc`` exits first or the time runs out."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.1)
    return False


def _viewer_problem(path: Path, n: int = 4) -> str:
    """The viewer log's panic message if there is one, else its last lines."""
    try:
        lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    for ln in lines:
        if "panicked at" in ln:
            return ln
    return " | ".join(lines[-n:])


class HeadlessViewer:
    """A headless Rerun viewer process (``rerun --headless``) that a recording streams into, for screenshots."""

    def __init__(self, rerun_exe: str, start_timeout_s: float = 30.0):
        import tempfile

        self.port = free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self._log = Path(tempfile.mkstemp(prefix="rerun-headless-", suffix=".log")[1])
        with open(self._log, "wb") as log:
            self.proc = subprocess.Popen(
                [rerun_exe, "--headless", "--hide-welcome-screen", "--bind", "127.0.0.1", "--port", str(self.port)],
                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            )
        if not _wait_for_port(self.port, self.proc, start_timeout_s):
            why = _viewer_problem(self._log)
            self.close()
            raise ValueError(
                f"the headless Rerun viewer did not start ({why or 'no output'}); it needs a Vulkan driver "
                "(Debian/Ubuntu: apt-get install mesa-vulkan-drivers); drop --screenshot to only write the .rrd"
            )
        from rerun.experimental import ViewerClient

        self.client = ViewerClient.connect(self.url)
        self.started = time.monotonic()

    def screenshot(self, png: Path, settle_s: float = 1.5, timeout_s: float = 60.0) -> Path:
        """Let the viewer ingest and lay out what it received, then save a PNG of the whole window.

        Waits ``settle_s`` and at least ``NOTIFICATION_S`` after the viewer started, so its start-up
        notifications have faded out of the picture.
        """
        time.sleep(max(settle_s, NOTIFICATION_S - (time.monotonic() - self.started)))
        if self.proc.poll() is not None:
            raise ValueError(self._failure(f"the headless Rerun viewer exited (code {self.proc.returncode})"))
        png = Path(png).resolve()
        before = png.stat().st_mtime_ns if png.exists() else None
        try:
            self.client.save_screenshot(str(png))
        except Exception as e:  # the SDK raises several kinds (connection, timeout, viewer error)
            raise ValueError(self._failure(f"the headless Rerun viewer could not take the screenshot ({e})")) from None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if png.exists() and png.stat().st_size > 0 and png.stat().st_mtime_ns != before:
                return png
            time.sleep(0.1)
        raise ValueError(f"the headless Rerun viewer did not write {png} within {timeout_s:.0f} s")

    def _failure(self, what: str) -> str:
        return (f"{what}; viewer says: {_viewer_problem(self._log) or 'nothing'}. The headless viewer needs a Vulkan "
                "driver (Debian/Ubuntu: apt-get install mesa-vulkan-drivers); the .rrd was written all the same, "
                "drop --screenshot to skip this step")

    def close(self) -> None:
        _terminate(self.proc)
        self._log.unlink(missing_ok=True)


class WebServer:
    """``rerun --serve-web``: a gRPC proxy plus the web viewer; recordings stream into it while they are made."""

    def __init__(self, plan: OutputPlan):
        self.plan = plan
        self.proc = subprocess.Popen(
            [plan.rerun_exe, "--serve-web", "--bind", plan.bind, "--port", str(plan.grpc_port),
             "--web-viewer-port", str(plan.web_port)],
            stdin=subprocess.DEVNULL,
        )
        if not _wait_for_port(plan.grpc_port, self.proc):
            self.close()
            raise ValueError(f"`rerun --serve-web` did not open port {plan.grpc_port}; is another program using "
                             "it? choose other --grpc-port / --web-port values")
        self.url = f"rerun+http://127.0.0.1:{plan.grpc_port}/proxy"
        host = "127.0.0.1" if plan.bind in ("0.0.0.0", "::") else plan.bind
        print(f"web viewer: http://{host}:{plan.web_port}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{plan.grpc_port}"
              "%2Fproxy", flush=True)

    def wait(self) -> None:
        print("serving the recording to the web viewer; press Ctrl-C to stop", flush=True)
        try:
            self.proc.wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        _terminate(self.proc)


@dataclass
class Outputs:
    """An open recording and the viewer processes it streams to (see :func:`open_recording`)."""

    rec: object
    plan: OutputPlan
    headless: HeadlessViewer | None = None
    web: WebServer | None = None

    def abort(self) -> None:
        """Close everything after an error (the .rrd keeps what was logged so far)."""
        self.rec.disconnect()
        if self.headless is not None:
            self.headless.close()
        if self.web is not None:
            self.web.close()

    def finish(self) -> None:
        """Close the recording (the .rrd is complete then), take the screenshot, keep serving for --serve-web."""
        plan = self.plan
        self.rec.flush()
        self.rec.disconnect()
        print(f"wrote {plan.rrd} ({plan.rrd.stat().st_size / 1e6:.2f} MB); open it with: rerun {plan.rrd}")
        if self.headless is not None:
            try:
                self.headless.screenshot(plan.screenshot)
            finally:
                self.headless.close()
            print(f"screenshot: {plan.screenshot}")
        if self.web is not None:
            self.web.wait()


def open_recording(application_id: str, recording_id: str, plan: OutputPlan, blueprint,
                   flush_tick_s: float = 1.0) -> Outputs:
    """A ``RecordingStream`` writing ``plan.rrd`` and streaming to the viewers the plan asks for.

    ``flush_tick_s``: how long logged rows are batched before being sent. Rerun's default (0.2 s) makes one small
    chunk per entity per flush; 1 s keeps a live rollout's file 3-4x smaller at a latency nobody watching a 10 Hz
    lab notices.
    """
    import datetime

    import rerun as rr

    batcher = rr.ChunkBatcherConfig.DEFAULT()
    batcher.flush_tick = datetime.timedelta(seconds=flush_tick_s)
    rec = rr.RecordingStream(application_id, recording_id=recording_id, batcher_config=batcher)
    out = Outputs(rec=rec, plan=plan)
    sinks = [rr.FileSink(str(plan.rrd))]
    try:
        if plan.screenshot is not None:
            out.headless = HeadlessViewer(plan.rerun_exe)
            sinks.append(rr.GrpcSink(out.headless.url))
        if plan.serve_web:
            out.web = WebServer(plan)
            sinks.append(rr.GrpcSink(out.web.url))
        if plan.spawn:
            # the native viewer, started as rr.spawn() does it (plan_output checked that a display exists); it
            # outlives this command, like `rerun FILE` would. A viewer already listening on the port is reused.
            if port_free(plan.grpc_port):
                proc = subprocess.Popen([plan.rerun_exe, "--port", str(plan.grpc_port), "--expect-data-soon"],
                                        start_new_session=True, stdin=subprocess.DEVNULL)
                if not _wait_for_port(plan.grpc_port, proc):
                    raise ValueError(f"the Rerun viewer did not start on port {plan.grpc_port}; run `rerun` yourself "
                                     "to see why, or drop --spawn and open the .rrd later")
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{plan.grpc_port}/proxy"))
    except BaseException:
        out.abort()
        raise
    rec.set_sinks(*sinks)
    rec.send_blueprint(blueprint, make_active=True, make_default=True)
    return out
