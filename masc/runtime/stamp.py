"""Header stamping shared by the in-process stepper and the bus publisher."""

from __future__ import annotations

from schemas import Header, Message


def stamp(
    msg: Message, *, seq: int, t_sim_s: float, t_mono_ns: int, trial_id: str, source: str
) -> Message:
    msg.header = Header(
        t_mono_ns=max(0, int(t_mono_ns)),
        t_sim_s=max(0.0, float(t_sim_s)),
        seq=seq,
        valid=msg.header.valid,
        trial_id=trial_id,
        source=source,
    )
    return msg
