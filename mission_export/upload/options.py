"""How an upload waits, retries and checks (`UploadOptions`), and what it did (`UploadResult`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

HOME_ITEM_POLICIES = ("auto", "send", "drop")


@dataclass(frozen=True)
class UploadOptions:
    """How an upload waits, retries and checks. Times in seconds.

    request_timeout_s, item_timeout_s: the mission protocol's recommended 1500 ms /
    250 ms (mavlink.io "Timeouts and Retries"): MISSION_COUNT and MISSION_REQUEST_LIST
    are re-sent every request_timeout_s; an item (or, reading back, an item request)
    is re-sent first after item_timeout_s, then backing off (doubling, at most
    request_timeout_s). retries: re-sends of one item (or item request) without an
    answer before the whole transfer is started again (MISSION_COUNT / REQUEST_LIST:
    the vehicle may have dropped it). Nothing gives up on a count: a transfer fails
    (TIMEOUT) when it has made no progress for stall_timeout_s (no new item requested
    or received), and total_timeout_s bounds everything one vehicle does, from connect
    to read-back (docs/upload.md, "Retries").
    boot_timeout_s: how long to wait for a vehicle that is booting (heartbeat
    BOOT / CALIBRATING, or refusing with NO_SPACE right after boot).
    home_item: "auto" (ArduPilot: send item 0; others: drop it), "send", "drop".
    check_speed_limits: read the autopilot's speed limits before uploading and
    refuse DO_CHANGE_SPEED outside them; set_speed_limits: widen them instead.
    """

    heartbeat_timeout_s: float = 5.0
    request_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    retries: int = 5
    stall_timeout_s: float = 10.0
    total_timeout_s: float = 60.0
    boot_timeout_s: float = 15.0
    boot_retry_s: float = 0.5
    param_timeout_s: float = 0.5
    param_retries: int = 2
    source_system: int = 255
    source_component: int = 190
    home_item: str = "auto"
    verify: bool = True
    check_speed_limits: bool = True
    set_speed_limits: bool = False

    def __post_init__(self) -> None:
        for name in ("heartbeat_timeout_s", "request_timeout_s", "item_timeout_s",
                     "stall_timeout_s", "total_timeout_s", "boot_timeout_s", "boot_retry_s",
                     "param_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"UploadOptions.{name}: must be a positive number, got {value!r}")
        for name in ("retries", "param_retries"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"UploadOptions.{name}: must be an integer >= 0, got {value!r}")
        for name in ("source_system", "source_component"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise ValueError(f"UploadOptions.{name}: must be 1..255, got {value!r}")
        if self.home_item not in HOME_ITEM_POLICIES:
            raise ValueError(f"UploadOptions.home_item: must be one of {HOME_ITEM_POLICIES}, "
                             f"got {self.home_item!r}")


@dataclass(frozen=True)
class UploadResult:
    """What happened to one vehicle's upload.

    accepted: the vehicle acknowledged the mission with MAV_MISSION_ACCEPTED.
    verified: the read-back matched what was sent (False when not checked).
    items: mission items sent (after the home-item policy).
    autopilot: 'ardupilotmega', 'px4', 'generic', ... (None before a heartbeat).
    error / error_code / stage: the typed error's message, its code (a
    MAV_MISSION_RESULT name for ack errors) and where it happened; None on success.
    """

    vehicle: str
    connection: str
    accepted: bool
    items: int
    elapsed_s: float
    verified: bool
    autopilot: str | None = None
    vehicle_type: str | None = None
    system_id: int | None = None
    error: str | None = None
    error_code: str | None = None
    stage: str | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
    fence_items: int = 0  # fence items accepted by the vehicle (0: none sent)
    fence_verified: bool = False  # the fence read back matched

    @property
    def ok(self) -> bool:
        """Accepted and no error (a requested read-back that failed is an error)."""
        return self.accepted and self.error is None

    def to_dict(self) -> dict:
        data = asdict(self)
        data["warnings"] = list(self.warnings)
        data["ok"] = self.ok
        return data

