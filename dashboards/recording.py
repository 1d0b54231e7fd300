"""Where a live recording goes: native viewer, web viewer, remote viewer, .rrd file, or several.

`open_recording` builds one `rr.RecordingStream` with every sink asked for (Rerun tees a stream to
several sinks with `set_sinks`): a spawned native viewer where a display exists, a gRPC server
plus the web viewer for browsers (`web=True`), a viewer or server elsewhere (`connect_url`), and a
file (`save_path`). With no display and nothing asked for, it records to a file and says how to
view it. `replay` shows a recorded file the same way.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
import urllib.parse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from dashboards.viewer import rerun_executable, viewer_env

APPLICATION_ID = "blimp"


def has_display(env: Mapping[str, str] | None = None) -> bool:
    """A native viewer window can open here (X11 or Wayland on Linux; always on macOS/Windows)."""
    env = os.environ if env is None else env
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def web_viewer_url(web_port: int, grpc_url: str, host: str = "127.0.0.1") -> str:
    """The browser URL of a served web viewer that connects to `grpc_url`."""
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"


def default_save_path(save_dir: Path, now_s: float | None = None) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(time.time() if now_s is None else now_s))
    return Path(save_dir) / f"blimp-{stamp}.rrd"


@dataclass(frozen=True)
class ViewerOptions:
    """Sinks of a live recording; any combination. See `open_recording`."""

    spawn: bool | None = None
    """Spawn the native viewer. None: when a display exists and neither web nor connect is set."""
    web: bool = False
    """Serve gRPC on `grpc_port` and the web viewer on `web_port` (open the printed URL)."""
    web_port: int = 9090
    grpc_port: int = 9876
    bind_ip: str = "0.0.0.0"
    connect_url: str | None = None
    """Stream to a running viewer or server, e.g. rerun+http://HOST:9876/proxy."""
    save_path: Path | None = None
    """Record to this .rrd file."""
    save_dir: Path = Path("recordings")
    """Where the headless default (no display, nothing else asked for) records."""
    spawn_port: int = 9876
    server_memory_limit: str = "4MiB"
    """Memory the gRPC server (web mode) keeps for viewers that join late, newest first (static
    data is always kept). The live stream is ~66 KB/s per simulated vehicle, so this is about the
    last minute: a browser that joins late takes that in before it is live (~10 s here), where
    256 MiB of backlog took 20 s at one minute into a session and would take hours later."""


@dataclass
class LiveRecording:
    """An open recording and where it goes: one stream for the file, one for live viewers.

    Both streams carry the same recording id. The file stream gets every row; the viewer stream
    is meant for `EntityLogger(live_rec=...)`, which thins it and never blocks on it (a viewer
    that lags makes Rerun's sender block: see `dashboards.sinks`).
    """

    file_rec: rr.RecordingStream | None = None
    view_rec: rr.RecordingStream | None = None
    sinks: list[str] = field(default_factory=list)
    save_path: Path | None = None
    grpc_url: str | None = None
    web_url: str | None = None

    @property
    def rec(self) -> rr.RecordingStream:
        """The main stream (the file's if there is one): for code that logs directly."""
        main = self.file_rec or self.view_rec
        assert main is not None
        return main

    @property
    def streams(self) -> list[rr.RecordingStream]:
        return [r for r in (self.file_rec, self.view_rec) if r is not None]

    def close(self, timeout_s: float = 1.0) -> bool:
        """Flush and disconnect every sink; False if a live viewer did not let go in
        `timeout_s` (Rerun's sender blocks on a stalled viewer; the file is closed first and
        is complete either way, and the caller may then exit without waiting for the viewer)."""
        if self.file_rec is not None:
            self.file_rec.flush()
            self.file_rec.disconnect()
        if self.view_rec is None:
            return True
        view_rec = self.view_rec

        def let_go() -> None:
            with contextlib.suppress(RuntimeError):  # "Flush timed out": a lagging viewer
                view_rec.flush(timeout_sec=timeout_s)
            view_rec.disconnect()

        closer = threading.Thread(target=let_go, name="viewer-close", daemon=True)
        closer.start()
        closer.join(timeout_s + 0.5)
        return not closer.is_alive()


def open_recording(options: ViewerOptions, *, application_id: str = APPLICATION_ID,
                   recording_id: str | None = None, recording_name: str | None = None,
                   blueprint: rrb.Blueprint | None = None,
                   env: Mapping[str, str] | None = None,
                   announce: Callable[[str], None] = print) -> LiveRecording:
    """Open the recording's streams with the sinks of `options`; `announce` gets one line per
    sink."""
    import uuid

    recording_id = recording_id or str(uuid.uuid4())
    live = LiveRecording()
    display = has_display(env)
    spawn = options.spawn
    if spawn is None:
        spawn = display and not options.web and options.connect_url is None
    save_path = options.save_path
    if not (spawn or options.web or options.connect_url or save_path):
        save_path = default_save_path(options.save_dir)
        announce(f"no display: recording to {save_path}; view it with `blimp replay {save_path}` "
                 "(or run with --web to watch live in a browser)")
    if save_path is not None:
        save_path = Path(save_path)
        save_path.parent.mkdir(parents=True, exist_ok=True)
        live.file_rec = rr.RecordingStream(application_id, recording_id=recording_id)
        # No footer: a footer's chunk manifest is kept in memory for the whole session and
        # grew telemetry by ~60 MB/min; the file stays a valid, streamable RRD.
        live.file_rec.set_sinks(rr.FileSink(str(save_path), write_footer=False),
                                default_blueprint=blueprint)
        live.save_path = save_path
        live.sinks.append(f"file {save_path}")
    viewer_sinks: list[object] = []
    if spawn or options.web or options.connect_url:
        live.view_rec = rr.RecordingStream(application_id, recording_id=recording_id)
    if options.connect_url:
        viewer_sinks.append(rr.GrpcSink(options.connect_url))
        live.sinks.append(f"viewer at {options.connect_url}")
    if spawn:
        rr.spawn(port=options.spawn_port, connect=False, executable_path=str(rerun_executable()),
                 recording=live.view_rec)
        url = f"rerun+http://127.0.0.1:{options.spawn_port}/proxy"
        viewer_sinks.append(rr.GrpcSink(url))
        live.sinks.append(f"native viewer on port {options.spawn_port}")
    server = None
    if options.web:
        # newest_first: a viewer that joins late gets the recent past first, then the older.
        server = rr.GrpcServerSink(options.bind_ip, options.grpc_port,
                                   server_memory_limit=options.server_memory_limit,
                                   newest_first=True)
        viewer_sinks.append(server)
    if live.view_rec is not None:
        live.view_rec.set_sinks(*viewer_sinks, default_blueprint=blueprint)  # type: ignore[arg-type]
    if server is not None:
        live.grpc_url = f"rerun+http://127.0.0.1:{options.grpc_port}/proxy"
        rr.serve_web_viewer(web_port=options.web_port, open_browser=False, connect_to=live.grpc_url)
        live.web_url = web_viewer_url(options.web_port, live.grpc_url)
        live.sinks.append(f"web viewer {live.web_url}")
        announce(f"web viewer: {live.web_url}  (gRPC {live.grpc_url})")
    for rec in live.streams:
        if recording_name:
            rec.send_recording_name(recording_name)
        if blueprint is not None:
            rec.send_blueprint(blueprint, make_active=True, make_default=True)
    return live


def replay_argv(rrd_path: str | Path, *, web: bool | None = None, web_port: int = 9090,
                grpc_port: int = 9876, env: Mapping[str, str] | None = None) -> list[str]:
    """The viewer command for a recorded file: native where a display exists, else web."""
    path = str(Path(rrd_path))
    if web is None:
        web = not has_display(env)
    exe = str(rerun_executable())
    if web:
        return [exe, "--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port),
                path]
    return [exe, path]


def replay(rrd_path: str | Path, *, web: bool | None = None, web_port: int = 9090,
           grpc_port: int = 9876, announce: Callable[[str], None] = print) -> int:
    """Show a recorded file until the viewer (or, in web mode, Ctrl-C) ends; returns its code."""
    path = Path(rrd_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    argv = replay_argv(path, web=web, web_port=web_port, grpc_port=grpc_port)
    if "--serve-web" in argv:
        url = web_viewer_url(web_port, f"rerun+http://127.0.0.1:{grpc_port}/proxy")
        announce(f"serving {path} to the web viewer: {url}  (Ctrl-C to stop)")
    proc = subprocess.Popen(argv, env=viewer_env(), start_new_session=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        return 0
