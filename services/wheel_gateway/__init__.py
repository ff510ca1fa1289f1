"""wheel_gateway service: torque envelope and watchdog, simulated wheel, G29 and CAN backends."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

#: The wheel is read between trials too (the pedal that starts a trial, the set-up checks):
#: masc.runtime.service runs a core between attempts.
RUNS_BETWEEN_TRIALS = True

if TYPE_CHECKING:
    from masc.runtime.core import Core
    from schemas import TrialConfig


_DEVICES: dict[str, Any] = {}


def build(cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The process table's factory (masc.runtime.service). ``--wheel-backend sim|g29|hardware``:
    the simulated wheel (default), a G29 alone, or a G29 with the CAN torque sensor. A hardware
    device is opened once per process and shared by the cores that follow each other."""
    import argparse
    import atexit

    from masc.runtime.config import load_params

    from .backends import SharedDevice, make_backend
    from .core import WheelGatewayCore
    from .params import WheelGatewayParams

    ap = argparse.ArgumentParser(prog="wheel_gateway")
    ap.add_argument("--wheel-backend", choices=["sim", "g29", "hardware"], default="sim")
    a = ap.parse_args(list(argv))
    if a.wheel_backend == "sim":
        return WheelGatewayCore(cfg)
    dev = _DEVICES.get(a.wheel_backend)
    if dev is None:
        wp = load_params("wheel_gateway", WheelGatewayParams)
        dev = SharedDevice(make_backend(a.wheel_backend, wp, cfg.seed))
        _DEVICES[a.wheel_backend] = dev
        atexit.register(dev.release)
    return WheelGatewayCore(cfg, backend=dev)
