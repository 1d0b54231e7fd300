"""Screenshots of a recording with no display: a headless Rerun viewer driven over gRPC.

The viewer runs as a child process (`rerun --headless`, software Vulkan from Debian's
`mesa-vulkan-drivers` where there is no GPU); `rerun.experimental.ViewerClient` opens the file,
moves the time cursor to the end and saves the picture. `rerun --screenshot-to` alone is not used:
it captures before a file's chunks have loaded, so its plots come out empty.
"""

from __future__ import annotations

import contextlib
import glob
import os
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import IO

from dashboards.viewer import RendererUnavailable, rerun_executable, viewer_env

VULKAN_ICD_GLOBS = ("/usr/share/vulkan/icd.d/*.json", "/etc/vulkan/icd.d/*.json")


class ScreenshotError(RuntimeError):
    """The viewer started but the screenshot failed (timeout, bad file)."""


def vulkan_drivers() -> list[str]:
    """Installed Vulkan ICD manifests (a software one is mesa-vulkan-drivers' lvp_icd)."""
    extra = os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES")
    found = [p for pattern in VULKAN_ICD_GLOBS for p in glob.glob(pattern)]
    if extra:
        found += [p for p in extra.split(os.pathsep) if os.path.exists(p)]
    return found


def renderer_problem() -> str | None:
    """Why a headless screenshot cannot work here, or None if it should."""
    if not vulkan_drivers():
        return ("no Vulkan driver installed: headless rendering needs a GPU driver or Debian's "
                "software Vulkan `mesa-vulkan-drivers` (apt-get install mesa-vulkan-drivers)")
    try:
        rerun_executable()
    except RendererUnavailable as exc:
        return str(exc)
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class HeadlessViewer:
    """A `rerun --headless` child on a free port; a context manager that always stops it."""

    def __init__(self, size: tuple[int, int] = (1280, 720), port: int | None = None) -> None:
        self.size = size
        self.port = port or _free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self.proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None
        self._output = ""
        self._stop_lock = threading.Lock()  # the timeout watchdog may stop us from its thread

    def __enter__(self) -> HeadlessViewer:
        problem = renderer_problem()
        if problem:
            raise RendererUnavailable(problem)
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 - closed in stop()
        argv = [str(rerun_executable()), "--headless", "--port", str(self.port),
                "--window-size", f"{self.size[0]}x{self.size[1]}", "--hide-welcome-screen"]
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=viewer_env(),
                                     start_new_session=True)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def output(self) -> str:
        """What the viewer printed so far (kept after stop())."""
        if self._log is not None and not self._log.closed:
            self._log.seek(0)
            self._output = self._log.read().decode(errors="replace")
        return self._output

    def stop(self) -> None:
        with self._stop_lock:
            self._stop()

    def _stop(self) -> None:
        proc = self.proc
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(3.0)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(3.0)
        self.proc = None
        self.output()
        if self._log is not None:
            self._log.close()

    def client(self, timeout_s: float) -> object:
        """A ViewerClient connected to this viewer, once it answers."""
        from rerun.experimental import ViewerClient

        deadline = time.monotonic() + timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            assert self.proc is not None
            if self.proc.poll() is not None:
                raise RendererUnavailable(
                    f"the headless viewer exited with code {self.proc.returncode}: "
                    f"{_tail(self.output())}")
            try:
                client = ViewerClient.connect(self.url)
                client.get_state()
                return client
            except Exception as exc:  # noqa: BLE001 - not listening yet
                last = exc
                time.sleep(0.2)
        raise ScreenshotError(
            f"the headless viewer did not answer within {timeout_s:.0f} s: {last}")


def _tail(text: str, lines: int = 5) -> str:
    kept = [ln for ln in text.strip().splitlines() if "XDG_RUNTIME_DIR" not in ln]
    return " | ".join(kept[-lines:]) or "(no output)"


def screenshot(rrd_path: str | Path, out_png: str | Path, size: tuple[int, int] = (1280, 720),
               *, timeout_s: float = 60.0, settle_s: float = 1.5) -> Path:
    """Render `rrd_path` (with its blueprint) at the end of its time range into `out_png`.

    The picture is `size` pixels. Raises RendererUnavailable when no renderer exists here (the
    message says what to install), ScreenshotError on a timeout or a viewer failure. The viewer
    child is always stopped, also on timeout.
    """
    rrd = Path(rrd_path).resolve()
    out = Path(out_png).resolve()
    if not rrd.is_file():
        raise FileNotFoundError(f"{rrd}: no such recording")
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    with HeadlessViewer(size) as viewer:
        watchdog = threading.Timer(timeout_s, viewer.stop)
        watchdog.daemon = True
        watchdog.start()
        try:
            client = viewer.client(timeout_s)
            client.open(str(rrd))  # type: ignore[attr-defined]
            _wait_loaded(client, started + timeout_s)
            client.set_time(play_state="following")  # type: ignore[attr-defined]
            time.sleep(settle_s)
            raw = out.with_suffix(".raw.png")
            client.save_screenshot(str(raw))  # type: ignore[attr-defined]
        except (RendererUnavailable, ScreenshotError):
            raise
        except Exception as exc:
            if time.monotonic() - started >= timeout_s:
                raise ScreenshotError(
                    f"screenshot of {rrd} timed out after {timeout_s:.0f} s") from exc
            raise ScreenshotError(f"screenshot of {rrd} failed: {exc}; viewer said: "
                                  f"{_tail(viewer.output())}") from exc
        finally:
            watchdog.cancel()
    _fit(raw, out, size)
    return out


def _wait_loaded(client: object, deadline: float) -> None:
    while time.monotonic() < deadline:
        state = client.get_state()  # type: ignore[attr-defined]
        if not state.loading and state.active_recording is not None:
            return
        time.sleep(0.2)
    raise ScreenshotError("the recording did not finish loading in time")


def _fit(raw: Path, out: Path, size: tuple[int, int]) -> None:
    """Scale the viewer's picture (it renders at its pixels-per-point) to exactly `size`."""
    from PIL import Image

    with Image.open(raw) as image:
        picture = image.convert("RGB")
        if picture.size != size:
            picture = picture.resize(size, Image.Resampling.LANCZOS)
        picture.save(out)
    raw.unlink(missing_ok=True)
