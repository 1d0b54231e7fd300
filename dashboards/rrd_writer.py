"""The recording file, written by our own thread so that a failing disk is seen at once.

Rerun's `FileSink` writes on Rerun's own thread and reports nothing to the caller: onto a full
disk it dropped a whole session silently, and the telemetry's counters said every message was
logged. Here Rerun's `FileSink` writes into a named pipe in a private temporary folder (so the
file is still Rerun's own single RRD stream, without a footer), and one thread of ours copies the
pipe into the real file with unbuffered writes: every failed write (ENOSPC, EIO, a removed disk,
an unwritable path) is counted with the bytes it lost and its reason, and the thread keeps
draining the pipe, so Rerun never blocks and the flight goes on; writing resumes by itself when
the file takes bytes again (the file then has a hole where the lost bytes were; the counters say
how many). (`rr.binary_stream` was the first try: each of its reads is a stream of its own with
a footer, and their concatenation fails Rerun's CRC check.)
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr


@dataclass(frozen=True)
class WriterHealth:
    written_bytes: int
    write_errors: int
    lost_bytes: int
    last_error: str | None


class RrdFileWriter:
    """Give `rec` a FileSink on a pipe and copy the pipe into `path`; count what is lost."""

    CHUNK_BYTES = 1 << 16

    def __init__(self, rec: rr.RecordingStream, path: Path) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._file: Any = None
        self.written_bytes = 0
        self.write_errors = 0
        self.lost_bytes = 0
        self.last_error: str | None = None
        self._folder = Path(tempfile.mkdtemp(prefix="blimp-rrd-"))  # 0700, ours only
        self._fifo = self._folder / "recording.pipe"
        os.mkfifo(self._fifo, 0o600)
        self._thread = threading.Thread(target=self._run, name="rrd-writer", daemon=True)
        self._thread.start()
        self._open()
        # No footer: a footer's chunk manifest is kept in memory for the whole session and grew
        # telemetry by ~60 MB/min; the file stays a valid, streamable RRD.
        rec.set_sinks(rr.FileSink(str(self._fifo), write_footer=False))

    def _open(self) -> bool:
        if self._file is not None:
            return True
        try:
            self._file = open(self.path, "wb", buffering=0)  # noqa: SIM115 - closed in close()
        except OSError as exc:
            self._failed(0, exc)
            return False
        return True

    def _failed(self, lost: int, exc: OSError) -> None:
        with self._lock:
            self.write_errors += 1
            self.lost_bytes += lost
            self.last_error = f"{exc.strerror or exc} ({self.path})"

    def _write(self, data: bytes) -> None:
        if not self._open():
            with self._lock:
                self.lost_bytes += len(data)
            return
        view = memoryview(data)
        while view:
            try:
                n = self._file.write(view)
            except OSError as exc:
                self._failed(len(view), exc)
                return
            if not n:
                self._failed(len(view), OSError(0, "the file took no bytes"))
                return
            view = view[n:]
            with self._lock:
                self.written_bytes += n

    def _run(self) -> None:
        # Blocks until Rerun's FileSink opens the pipe; ends when it closes it (disconnect).
        with open(self._fifo, "rb", buffering=0) as pipe:
            while True:
                data = pipe.read(self.CHUNK_BYTES)
                if not data:
                    return
                self._write(data)

    def health(self) -> WriterHealth:
        with self._lock:
            return WriterHealth(self.written_bytes, self.write_errors, self.lost_bytes,
                                self.last_error)

    def close(self, timeout_s: float = 5.0) -> WriterHealth:
        """After the stream's disconnect (which closes the pipe): the last bytes, the file."""
        self._thread.join(timeout_s)
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None
        with contextlib.suppress(OSError):
            self._fifo.unlink()
            self._folder.rmdir()
        return self.health()
