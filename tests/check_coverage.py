"""Line-coverage floors per module, checked after `make pytest` (which runs pytest --cov).

    python tests/check_coverage.py [--data var/.coverage]

The floors are in pyproject.toml, [tool.masc.coverage_floors] (module path -> percent), set just
under what the suite measures (docs/testing.md): a floor catches tests that stop running a core,
not a percentage to chase. Prints each module's coverage; exits 1 when one is below its floor.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def floors(pyproject: Path = REPO / "pyproject.toml") -> dict[str, float]:
    data = tomllib.loads(pyproject.read_text())
    return {k: float(v) for k, v in data["tool"]["masc"]["coverage_floors"].items()}


def measured(data_file: Path, paths: list[str]) -> dict[str, float | None]:
    """Percent of statements run per module (None: not measured at all)."""
    import coverage

    cov = coverage.Coverage(data_file=str(data_file), config_file=str(REPO / "pyproject.toml"))
    cov.load()
    out: dict[str, float | None] = {}
    measured_files = {str(Path(f).resolve()) for f in cov.get_data().measured_files()}
    for p in paths:
        f = str((REPO / p).resolve())
        if f not in measured_files:
            out[p] = None
            continue
        _, statements, _, missing, _ = cov.analysis2(f)
        out[p] = 100.0 * (len(statements) - len(missing)) / len(statements) if statements else 100
    return out


def check(got: dict[str, float | None], want: dict[str, float]) -> list[str]:
    bad = []
    for p, floor in want.items():
        pct = got.get(p)
        if pct is None:
            bad.append(f"{p}: not run by the suite (floor {floor:g} %)")
        elif pct < floor:
            bad.append(f"{p}: {pct:.1f} % < floor {floor:g} %")
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="check_coverage", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=REPO / "var" / ".coverage")
    a = ap.parse_args(argv)
    if not a.data.exists():
        print(f"no coverage data at {a.data}: run `make pytest` (pytest --cov)", file=sys.stderr)
        return 1
    want = floors()
    got = measured(a.data, list(want))
    for p, floor in want.items():
        pct = got[p]
        shown = "   -  " if pct is None else f"{pct:5.1f} %"
        print(f"{p:40s} {shown}   floor {floor:g} %")
    bad = check(got, want)
    for line in bad:
        print("coverage below its floor: " + line, file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
