"""Configuration of the telemetry service: which vehicles to record, where the recording goes."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, field_validator

from schemas.common import VehicleId

VehicleSelector = str
"""A vehicle id, or '*' for every vehicle on the network."""


class RingConfig(BaseModel):
    """A world-fixed target ring drawn in the 3D scene."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field("target", pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$")
    center_ned_m: tuple[float, float, float] = Field(description="Ring centre, world NED, m.")
    radius_m: float = Field(0.5, gt=0, le=10)
    normal_ned: tuple[float, float, float] = Field(
        (1.0, 0.0, 0.0), description="Direction the ring is flown through (need not be unit).")


class TelemetryConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    vehicle_id: VehicleId = Field("blimp1", description="This service's own id: its heartbeat key.")
    vehicles: tuple[VehicleSelector, ...] = Field(
        ("*",), min_length=1,
        description="Vehicles to record: ids, or '*' for every vehicle (found as they appear).",
    )

    @field_validator("vehicles")
    @classmethod
    def _valid_selectors(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        for vid in value:
            if vid != "*":
                TypeAdapter(VehicleId).validate_python(vid)  # one key chunk, as the schemas say
        return value

    # Where the recording goes (any combination; see dashboards.recording.open_recording).
    spawn: bool | None = Field(None, description="Native viewer; None: when a display exists.")
    web: bool = Field(False, description="Serve the web viewer and print its URL.")
    web_port: int = Field(9090, ge=0, le=65535)
    grpc_port: int = Field(9876, ge=0, le=65535)
    connect_url: str | None = Field(None, description="Stream to a running viewer at this URL.")
    server_memory_limit: str = Field(
        "4MiB", pattern=r"^\d+(\.\d+)?\s*([KMG]i?B|B|%)$",
        description="Web mode: what the gRPC server keeps for viewers that join late (newest "
        "first; static data is always kept).")
    save_path: Path | None = Field(None, description="Record to this .rrd file.")
    save_dir: Path = Field(Path("recordings"), description="Headless default: record here.")
    recording_id: str | None = Field(None, description="Share one recording across processes.")
    # Pipeline.
    queue_size: int = Field(20000, ge=100, le=1_000_000,
                            description="Messages buffered between the bus and the logger.")
    flush_interval_s: float = Field(
        0.2, gt=0, le=5, description="Buffered rows are sent this often (one Rerun chunk per "
        "entity per flush; live viewers get them gathered every 0.4 s, see dashboards.sinks).")
    max_vehicles: int = Field(16, ge=1, le=256,
                              description="Vehicles tracked at most; later ones are counted.")
    stop_drain_s: float = Field(0.3, gt=0, le=5,
                                description="On stop, queued messages are logged this long.")
    live_period_s: float = Field(
        0.1, gt=0, le=1, description="Live viewers get at most one row per series per this "
        "much vehicle time (the file gets every row): a browser on a small machine keeps up.")
    health_period_s: float = Field(1.0, gt=0, le=60, description="Health summary period.")
    stale_after_s: float = Field(3.0, gt=0, description="A heartbeat older than this is stale.")
    rings: tuple[RingConfig, ...] = ()
    vehicle_file: Path | None = Field(None, description="Vehicle TOML, for the 3D geometry.")
    duration_s: float | None = Field(None, gt=0, description="Stop after this many seconds.")

