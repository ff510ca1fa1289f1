"""wheel_gateway service: torque envelope and watchdog, simulated wheel, G29 and CAN backends."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from masc.runtime.core import Core
    from schemas import TrialConfig


def build(cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The process table's factory (masc.runtime.service). ``--wheel-backend sim|g29|hardware``:
    the simulated wheel (default), a G29 alone, or a G29 with the CAN torque sensor."""
    import argparse

    from masc.runtime.config import load_params

    from .backends import make_backend
    from .core import WheelGatewayCore
    from .params import WheelGatewayParams

    ap = argparse.ArgumentParser(prog="wheel_gateway")
    ap.add_argument("--wheel-backend", choices=["sim", "g29", "hardware"], default="sim")
    a = ap.parse_args(list(argv))
    if a.wheel_backend == "sim":
        return WheelGatewayCore(cfg)
    wp = load_params("wheel_gateway", WheelGatewayParams)
    return WheelGatewayCore(cfg, backend=make_backend(a.wheel_backend, wp, cfg.seed))
