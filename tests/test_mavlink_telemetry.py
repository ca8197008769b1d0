"""The telemetry cache read by the rung while the client's I/O thread keeps writing it."""

from __future__ import annotations

from mfrl.mavlink.telemetry import Telemetry


class _Attitude:
    """An ATTITUDE whose every read lets one more message arrive, as the I/O thread may."""

    def __init__(self, cache: Telemetry, ms: int) -> None:
        self.cache, self.ms = cache, ms

    @property
    def time_boot_ms(self) -> int:
        if len(self.cache.attitudes) < 60:
            self.cache.attitudes.append(_Attitude(self.cache, 10_000_000))
        return self.ms


def test_attitude_lookup_survives_messages_arriving_meanwhile():
    cache = Telemetry()
    cache._init_telemetry(target_system=1, gcs_system=255)
    for ms in (1000, 2000, 3000):
        cache.attitudes.append(_Attitude(cache, ms))
    assert cache.attitude_at(2.1).ms == 2000
    assert len(cache.attitudes) > 3  # messages did arrive during the lookup
