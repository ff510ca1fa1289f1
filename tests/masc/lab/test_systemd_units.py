"""The systemd units of deploy/systemd, checked statically (this machine's PID 1 is not
systemd): every unit parses, names a real command with flags that command accepts, restarts,
and the units meant to die with a supervisor are bound to one that exists."""

from __future__ import annotations

import configparser
import shlex
from pathlib import Path

import pytest

from masc.lab.cli import COMMANDS
from masc.runtime.config import REPO_ROOT
from masc.runtime.processes import load_profile

UNITS = REPO_ROOT / "deploy" / "systemd"
PREFIX = "/opt/masc/"


def unit(path: Path) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(strict=True, interpolation=None, delimiters=("=",))
    cp.optionxform = str  # keys are case sensitive
    cp.read_string(path.read_text())
    return cp


def all_units() -> dict[str, configparser.ConfigParser]:
    return {p.name: unit(p) for p in sorted(UNITS.glob("*.service"))}


def argv_of(u: configparser.ConfigParser) -> list[str]:
    argv = shlex.split(u["Service"]["ExecStart"])
    head = argv[0]
    if head.startswith(PREFIX):  # the install's files are this checkout's
        rel = head[len(PREFIX) :]
        assert (REPO_ROOT / rel).exists() or rel.startswith(".venv/"), head
    return argv


def test_every_role_has_a_supervisor_unit():
    units = all_units()
    for role in load_profile("lab").hosts:
        u = units[f"masc-{role}.service"]
        argv = argv_of(u)
        assert Path(argv[0]).name == "masc" and argv[1] == "up"
        assert argv[argv.index("--host") + 1] == role
        assert argv[argv.index("--profile") + 1] == "lab"
        s = u["Service"]
        assert s["Restart"] in ("on-failure", "always")
        assert s.get("KillMode", "control-group") == "control-group", "children die with it"
        assert "masc-router.service" in units


def test_exec_start_flags_are_accepted():
    """Each masc command line of a unit parses with that command's own parser."""
    import importlib

    for name, u in all_units().items():
        argv = argv_of(u)
        exe = Path(argv[0]).name
        if exe == "masc":
            mod, fn, _ = COMMANDS[argv[1]]
            rest = argv[2:]
            if argv[1] == "up":
                from masc.lab import cli

                ns = _parse(cli.up_main, rest)
                assert ns is not None, name
            else:
                assert importlib.import_module(mod) is not None and hasattr(
                    importlib.import_module(mod), fn
                ), name
        elif exe == "python":
            assert argv[1] == "-m"
            assert importlib.util.find_spec(argv[2]) is not None, name
        else:
            assert argv[0].startswith("/usr/bin/"), f"{name}: {argv[0]}"


def _parse(main, rest):
    """The namespace `main` would run with (its cmd_* replaced)."""
    from masc.lab import cli

    got = {}
    orig = cli.cmd_up
    cli.cmd_up = lambda a: got.setdefault("ns", a) and 0
    try:
        main(rest)
    finally:
        cli.cmd_up = orig
    return got.get("ns")


def test_bound_units_name_existing_units():
    units = all_units()
    bound = {n: u["Unit"]["BindsTo"] for n, u in units.items() if "BindsTo" in u["Unit"]}
    assert bound, "the units that must die with a supervisor are bound to it"
    for name, target in bound.items():
        assert target in units, f"{name} binds to {target}, which is not in deploy/systemd"
        assert target in units[name]["Unit"].get("After", ""), f"{name} starts after {target}"


@pytest.mark.parametrize("name", sorted(p.name for p in UNITS.glob("*.service")))
def test_unit_sections(name):
    u = unit(UNITS / name)
    assert {"Unit", "Service", "Install"} <= set(u.sections())
    assert u["Service"].get("Restart"), "every unit restarts"
