"""Every topic decoder rejects bad payloads, counts them, never crashes, never forwards."""

import json

import pytest
from pydantic import ValidationError

from schemas import (
    MAX_PAYLOAD_BYTES,
    TOPICS,
    Rejected,
    SeqCheck,
    VehicleState,
    WheelCommand,
    decode,
    encode,
    unstamped,
)
from schemas.codec import json_schema


def _good_cmd(source="arbiter", seq=1):
    m = WheelCommand(header=unstamped(), tau_ff_nm=0.5, engage=True)
    m.header = m.header.model_copy(update={"source": source, "seq": seq})
    return m


def test_round_trip():
    m = _good_cmd()
    assert decode(TOPICS["wheel/command"], encode(m)) == m


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d.update(tau_ff_nm="1.5"),
        lambda d: d.update(tau_ff_nm=True),
        lambda d: d.update(tau_ff_nm=None),
        lambda d: d.pop("tau_ff_nm"),
        lambda d: d.update(extra_field=1),
        lambda d: d.update(tau_ff_nm=1e6),
        lambda d: d["header"].update(seq=-1),
        lambda d: d.pop("header"),
        lambda d: d.update(engage="yes"),
    ],
)
def test_field_faults_rejected(mutate):
    d = json.loads(encode(_good_cmd()))
    mutate(d)
    with pytest.raises(Rejected) as e:
        decode(TOPICS["wheel/command"], json.dumps(d).encode())
    assert e.value.reason == "invalid"


@pytest.mark.parametrize("token", [b"NaN", b"Infinity", b"-Infinity", b"1e999"])
def test_non_finite_rejected(token):
    raw = encode(_good_cmd()).replace(b'"tau_ff_nm":0.5', b'"tau_ff_nm":' + token)
    assert token in raw
    with pytest.raises(Rejected):
        decode(TOPICS["wheel/command"], raw)


def test_garbage_and_oversize():
    for raw in (b"", b"{", b"[]", b"\xff\xfe", b"null"):
        with pytest.raises(Rejected):
            decode(TOPICS["wheel/command"], raw)
    with pytest.raises(Rejected) as e:
        decode(TOPICS["wheel/command"], b" " * (MAX_PAYLOAD_BYTES + 1))
    assert e.value.reason == "oversize"


def test_wrong_publisher_rejected():
    with pytest.raises(Rejected) as e:
        decode(TOPICS["wheel/command"], encode(_good_cmd(source="driver")))
    assert e.value.reason == "publisher"


def test_sequence_old_duplicate_and_gaps():
    sc = SeqCheck()
    sc.check("wheel/command", _good_cmd(seq=1))
    with pytest.raises(Rejected):
        sc.check("wheel/command", _good_cmd(seq=1))
    sc.check("wheel/command", _good_cmd(seq=5))
    assert sc.gaps["wheel/command"] == 3
    with pytest.raises(Rejected):
        sc.check("wheel/command", _good_cmd(seq=4))


@pytest.mark.parametrize("key", sorted(TOPICS))
def test_every_topic_rejects_junk_and_has_schema(key):
    spec = TOPICS[key]
    schema = json_schema(spec)
    assert schema["type"] == "object" and "header" in schema["properties"]
    for raw in (b'{"header": 1}', b"{}", b'{"header": {}, "x": NaN}'):
        with pytest.raises(Rejected):
            decode(spec, raw)


def test_neutral_builders_fill_the_rest_and_still_validate():
    from pydantic import ValidationError

    from schemas import VehicleState, WheelState

    v = VehicleState.neutral(x_m=3.0, u_mps=12.5, s_m=3.0)
    assert (v.x_m, v.u_mps, v.y_m, v.on_road, v.liftoff) == (3.0, 12.5, 0.0, True, False)
    v.header = v.header.model_copy(update={"source": "vehicle", "seq": 1})
    assert decode(TOPICS["vehicle/state"], encode(v)) == v
    w = WheelState.neutral(angle_rad=0.2, paddle_left=True)
    assert (w.angle_rad, w.paddle_left, w.tau_h_nm, w.engaged) == (0.2, True, 0.0, True)
    with pytest.raises(ValidationError):
        VehicleState.neutral(pitch_rad=99.0)  # out of range, as in any message
    with pytest.raises(ValidationError):
        WheelState.neutral(angle_rad="0.2")  # no coercion
    with pytest.raises(ValidationError):
        WheelState.neutral(no_such_field=1.0)


def test_unstamped_headers_are_shared_and_cannot_change():
    """The cores' placeholder headers are one shared instance per `valid` (no new object per
    message); a header is immutable, so sharing it is safe, and stamping gives a new one."""
    from masc.runtime.stamp import stamp

    assert unstamped() is unstamped(True) and unstamped(False) is unstamped(valid=False)
    assert unstamped().valid and not unstamped(False).valid
    with pytest.raises(ValidationError):
        unstamped().trial_id = "t1"
    v = VehicleState.model_validate({**VehicleState.zeroed_fields(), "wheel_loads_n": [0.0] * 4})
    stamp(v, seq=3, t_sim_s=0.5, t_mono_ns=500, trial_id="t1", source="vehicle")
    assert (v.header.seq, v.header.trial_id, v.header.source) == (3, "t1", "vehicle")
    assert unstamped().seq == 0 and unstamped().trial_id == "" and unstamped().source == ""
