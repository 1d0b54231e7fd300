"""What a Rerun web viewer shows, read from the page: its time cursor and data range per timeline;
and the headless Chromium the viewer measurements and tests drive (`CHROMIUM`, its flags, the
page's started and crashed probes).

`window._handle.viewer_state()` (rerun 0.41's WebHandle) returns the Viewer Control API's
`GetStateResponse`, protobuf-encoded. No Python classes for it ship with rerun-sdk, so this reads
the few fields needed straight from the wire format (field numbers seen in that message:
recording = 3; in it, timeline = 2 {name = 1.1, range = 3 {min = 1, max = 2}} and current time =
3 {timeline = 1.1, time = 3.1}). A change of that message breaks this reader loudly (no cursor).
"""

from __future__ import annotations

from dataclasses import dataclass, field

VIEWER_STATE_JS = "() => Array.from(window._handle.viewer_state())"

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
]
# The page's own loader: the canvas turns "visible" and `window._handle` is set once the Wasm
# app has started; until then the page is the dark loading screen.
STARTED_JS = """() => {
  const canvas = document.getElementById('the_canvas_id');
  return window._handle !== undefined && canvas !== null && canvas.classList.contains('visible');
}"""
CRASHED_JS = """() => document.body.innerText.includes('Rerun has crashed')
  || document.body.innerText.includes('An error occurred during loading')"""


def _varint(b: bytes, i: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        c = b[i]
        i += 1
        result |= (c & 0x7F) << shift
        shift += 7
        if not c & 0x80:
            return result, i


def _fields(b: bytes) -> list[tuple[int, int | bytes]]:
    out: list[tuple[int, int | bytes]] = []
    i = 0
    while i < len(b):
        key, i = _varint(b, i)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, i = _varint(b, i)
        elif wire == 1:
            value, i = int.from_bytes(b[i:i + 8], "little"), i + 8
        elif wire == 5:
            value, i = int.from_bytes(b[i:i + 4], "little"), i + 4
        elif wire == 2:
            n, i = _varint(b, i)
            value, i = b[i:i + n], i + n
        else:
            raise ValueError(f"protobuf wire type {wire} not expected")
        out.append((number, value))
    return out


def _sub(b: bytes, number: int) -> list[bytes]:
    return [v for n, v in _fields(b) if n == number and isinstance(v, bytes)]


def _int(b: bytes, number: int) -> int:
    values = [v for n, v in _fields(b) if n == number and isinstance(v, int)]
    return values[0] if values else 0  # protobuf omits a zero


@dataclass
class ViewerTimes:
    """Per recording: the time cursor (timeline, ns) and each timeline's data range (ns)."""

    cursor: dict[str, int] = field(default_factory=dict)
    ranges: dict[str, tuple[int, int]] = field(default_factory=dict)


def viewer_times(state: bytes) -> ViewerTimes:
    """The first recording's cursor and ranges (the blueprint store is not a recording)."""
    out = ViewerTimes()
    for recording in _sub(state, 3):
        for timeline in _sub(recording, 2):
            names = _sub(timeline, 1)
            ranges = _sub(timeline, 3)
            if names and ranges:
                name = _sub(names[0], 1)[0].decode()
                out.ranges[name] = (_int(ranges[0], 1), _int(ranges[0], 2))
        for cursor in _sub(recording, 3):
            names, times = _sub(cursor, 1), _sub(cursor, 3)
            if names and times:
                out.cursor[_sub(names[0], 1)[0].decode()] = _int(times[0], 1)
        if out.ranges:
            return out
    return out
