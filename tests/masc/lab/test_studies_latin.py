"""Latin squares and study presets (masc/lab/studies.py, studies/*.yaml)."""

from __future__ import annotations

import itertools
import json
from collections import Counter
from pathlib import Path

import pytest
import yaml

from masc.lab import studies as S  # noqa: N812 - short alias for the module under test


def _is_latin(rows: list[list[int]], n: int) -> bool:
    cols_ok = all(sorted(r[j] for r in rows) == list(range(n)) for j in range(n))
    return all(sorted(r) == list(range(n)) for r in rows) and cols_ok


@pytest.mark.parametrize("n", [2, 4, 6, 8, 12])
def test_williams_even_each_condition_once_per_position_and_pairs_once(n: int) -> None:
    sq = S.williams_square(n)
    assert len(sq) == n
    assert _is_latin(sq, n)
    pairs = Counter((a, b) for row in sq for a, b in itertools.pairwise(row))
    # every ordered pair of distinct conditions adjacent exactly once across the square
    assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs.values()) == {1}


@pytest.mark.parametrize("n", [3, 5, 7])
def test_williams_odd_uses_two_squares(n: int) -> None:
    sq = S.williams_square(n)
    assert len(sq) == 2 * n
    assert _is_latin(sq[:n], n) and _is_latin(sq[n:], n)
    pairs = Counter((a, b) for row in sq for a, b in itertools.pairwise(row))
    assert len(pairs) == n * (n - 1) and set(pairs.values()) == {2}


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6])
def test_cyclic_square_is_latin(n: int) -> None:
    assert _is_latin(S.cyclic_square(n), n)


def test_every_preset_loads_and_matches_the_spec() -> None:
    want = {
        "exp1": (8, 8),
        "exp2": (12, 4),
        "exp3": (12, 4),
        "exp4": (18, 6),
        "exp5": (24, 12),
        "pilot1": (8, 4),
        "pilot2": (8, 2),
    }
    assert set(S.list_studies()) >= set(want)
    for name, (n_part, n_cond) in want.items():
        st = S.load_study(name)
        assert st.participants == n_part
        assert len(st.condition_ids) == n_cond == st.latin_square.size
        for c in st.condition_ids:  # every condition makes a valid trial configuration
            st.trial_config(c, 0, trial_id="x")


def test_exp1_levels_map_to_trial_fields() -> None:
    st = S.load_study("exp1")
    cfg = st.trial_config("adaptive-biased-2.5hz", 3)
    assert (cfg.consolidation, cfg.bias_m, cfg.refresh_hz, cfg.workload) == (
        "adaptive",
        -0.8,  # position 3: to the right (bias_sides left, right)
        2.5,
        "known:100",
    )
    assert cfg.track == st.tracks[3 % len(st.tracks)]
    assert S.load_study("exp2").trial_config("modified-low_high", 0).pace_schedule == [
        "low",
        "high",
    ]


@pytest.mark.parametrize("name", ["exp3", "exp5", "pilot2"])
def test_schedule_each_condition_once_per_participant_and_row_k_mod_rows(name: str) -> None:
    st = S.load_study(name)
    rows = len(st.square())
    sched = st.schedule(2 * rows + 1)
    for k, (who, order) in enumerate(sched.items()):
        assert who == S.participant_label(k, 2 * rows + 1)
        assert sorted(order) == sorted(st.condition_ids)
        assert order == st.order(k % rows)
    # across one full set of rows each condition appears once in each position
    for pos in range(len(st.condition_ids)):
        assert sorted(st.order(k)[pos] for k in range(rows)) == sorted(st.condition_ids)


def test_cli_schedule_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert S.main(["schedule", "exp3", "--participants", "4", "--json"]) == 0
    sched = json.loads(capsys.readouterr().out)
    assert list(sched) == ["sub-01", "sub-02", "sub-03", "sub-04"]
    assert all(sorted(v) == sorted(S.load_study("exp3").condition_ids) for v in sched.values())
    assert S.main(["list"]) == 0
    assert "exp5" in capsys.readouterr().out


def _custom(tmp_path: Path, **changes: object) -> Path:
    raw = yaml.safe_load((S.STUDIES_DIR / "exp3.yaml").read_text())
    raw.update(changes)
    raw["name"] = "custom"
    p = tmp_path / "custom.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_custom_study_file_loads(tmp_path: Path) -> None:
    st = S.load_study(_custom(tmp_path, participants=3))
    assert st.name == "custom" and st.participants == 3


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"latin_square": {"size": 5}}, "latin_square.size 5"),
        ({"base": {"seed": 3}}, "cannot set ['seed']"),
        ({"tracks": ["9"]}, "track '9'"),
        (
            {
                "factors": [
                    {
                        "name": "speed",
                        "levels": [
                            {"id": "a", "set": {"speed": "warp"}},
                            {"id": "b", "set": {"speed": "low"}},
                        ],
                    }
                ],
                "latin_square": {"size": 2},
            },
            "condition 'a'",
        ),
        ({"extra_key": 1}, "extra_key"),
        ({"latin_square": {"size": 4, "balance": "magic"}}, "balance"),
    ],
)
def test_bad_custom_study_gives_a_clear_error(tmp_path: Path, changes: dict, needle: str) -> None:
    with pytest.raises(S.StudyError) as exc:
        S.load_study(_custom(tmp_path, **changes))
    assert needle in str(exc.value)


def test_unknown_study_names_the_presets() -> None:
    with pytest.raises(S.StudyError, match="presets are"):
        S.load_study("exp99")
    assert S.main(["schedule", "exp99"]) == 2


def test_each_preset_states_its_session_length():
    for name in S.list_studies():
        st = S.load_study(name)
        stated = st.session.expected_minutes
        assert stated is not None, name
        assert abs(stated - st.estimated_minutes()) <= 0.2 * stated, name
