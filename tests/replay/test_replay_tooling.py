"""The tools around the replay tests: the mutation generator (tests/replay/mutate.py), the
coverage floors (tests/check_coverage.py) and the per-file durations (tests/helpers)."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


mutate = _load("replay_mutate", REPO / "tests" / "replay" / "mutate.py")
check_coverage = _load("check_coverage", REPO / "tests" / "check_coverage.py")


@pytest.fixture(scope="module")
def modules():
    return mutate.case_modules()


def test_at_least_ten_mutants_per_core(modules):
    for module, cases in modules.items():
        assert cases
        n = len(mutate.mutants(module, 20))
        assert n >= 10 or module == "services.workload.core", (module, n)
    # the workload core is a thin wrapper: its estimator is mutated with it
    core = len(mutate.mutants("services.workload.core", 20))
    est = len(mutate.mutants("services.workload.estimator", 20))
    assert core + est >= 10


def test_equivalence_declarations_match_mutants(modules):
    """Every declared equivalent is a mutant the generator makes (none left behind by a change
    of the code), with a reason, and none of them is run."""
    for module in modules:
        assert mutate.stale_declarations(module) == [], module
        for before, after, why, *_ in mutate.EQUIVALENT.get(module, ()):
            assert why and before != after
        assert all(mutate.equivalent(m) is None for m in mutate.mutants(module, 20))


def test_mutants_are_one_line_and_deterministic():
    a = mutate.mutants("services.arbiter.core", 20)
    b = mutate.mutants("services.arbiter.core", 20)
    assert [m.source for m in a] == [m.source for m in b]
    original = mutate.module_path("services.arbiter.core").read_text().splitlines()
    for m in a:
        lines = m.source.splitlines()
        assert len(lines) == len(original)
        changed = [i for i, (x, y) in enumerate(zip(original, lines, strict=True)) if x != y]
        assert changed == [m.line - 1], m.describe()
        ast.parse(m.source)


def test_mutation_kinds(tmp_path, monkeypatch):
    src = (
        "@dataclass(frozen=True)\n"
        "class P:\n"
        "    x: int = 0\n"
        "\n"
        "\n"
        "def f(a, b, c):\n"
        "    if a < b and not c:\n"
        "        return min(a + 2.0, b) * -c\n"
        "    return max(0.0, a) if True else b\n"
    )
    monkeypatch.setattr(mutate, "REPO", tmp_path)
    (tmp_path / "m.py").write_text(src)
    kinds = {m.kind for m in mutate.mutants("m")}
    assert kinds == {
        "negate comparison",
        "negate condition",
        "swap and/or",
        "drop not",
        "drop min",
        "drop max",
        "swap operator",
        "change constant",
        "drop minus",
        "swap True/False",
    }
    assert 1 not in {m.line for m in mutate.mutants("m")}  # decorators are not mutated
    afters = {m.after for m in mutate.mutants("m")}
    assert "return (a + 2.0) * -c" in afters  # min dropped, its non-constant argument kept
    assert "return (a) if True else b" in afters  # max(0.0, a): the constant dropped
    assert "return min(a + (2.2), b) * -c" in afters


def test_not_replayed_methods_are_not_mutated():
    lines = {m.line for m in mutate.mutants("services.participant.core")}
    src = mutate.module_path("services.participant.core").read_text()
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name in ("survey", "experience"):
            assert not lines & set(range(node.lineno, node.end_lineno + 1))


def test_coverage_floors_check():
    floors = check_coverage.floors()
    assert "services/wheel_gateway/envelope.py" in floors
    assert all(p.startswith("services/") and 0 < f <= 100 for p, f in floors.items())
    got = {"a.py": 91.0, "b.py": 80.0, "c.py": None}
    bad = check_coverage.check(got, {"a.py": 90, "b.py": 85, "c.py": 50})
    assert bad == ["b.py: 80.0 % < floor 85 %", "c.py: not run by the suite (floor 50 %)"]


def test_durations_table():
    import durations_report

    text = durations_report.table(
        {"tests/a.py": 3.0, "tests/b.py": 1.0}, {"tests/a.py": {"x", "y"}, "tests/b.py": {"z"}}, 5
    )
    lines = text.splitlines()
    assert lines[1].split() == ["tests/a.py", "2", "3.00", "75.0%"]
    assert lines[-1].split()[:3] == ["total", "3", "4.00"] and "wall time 5 s" in lines[-1]


@pytest.mark.slow
def test_mutant_runner_kills_a_changed_envelope(tmp_path):
    """The runner end to end on the wheel gateway's replay (three short pytest runs): the
    unmutated replay passes, a mutant of the envelope's rate limit is loaded in place of the
    module and killed, a declared equivalent is loaded and survives."""
    module = "services.wheel_gateway.envelope"
    pool = mutate.candidates(module)
    killer = next(m for m in pool if "(p.rate_up_nm_per_s / dt)" in m.after)
    same = next(m for m in pool if mutate.equivalent(m) is not None)
    got = mutate.run_module(module, ["wheel_gateway"], [killer, same], tmp_path)
    assert [o.status for o in got] == ["killed", "survived"], [o.mutant.describe() for o in got]
