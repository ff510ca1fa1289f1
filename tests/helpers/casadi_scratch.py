"""Test helpers: scratch copies of the installed casadi package, as installed or with
comma-deps-acados' files over it.

A scratch site folder holds casadi's dist-info (copied) and every file of casadi's RECORD as a
symlink to the installed one; the files a test overrides are real files. Put on PYTHONPATH, it
is imported instead of the environment's casadi (sys.path puts PYTHONPATH before
site-packages), with casadi's plugins resolved next to the scratch libcasadi.so.

acados' versions of the shared files come from what is already on disk, never the network: a
wheel named by MASC_ACADOS_WHEEL, else the unpacked wheel in uv's cache (the one `make setup`
installed from). Each file is checked against the sha256 in comma-deps-acados' own RECORD.
"""

from __future__ import annotations

import base64
import hashlib
import importlib.metadata as md
import os
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.autonomy.selfcheck import ACADOS, CASADI

REPO = Path(__file__).resolve().parents[2]


def b64_sha256(data: bytes) -> str:
    return base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def installed_site(name: str = CASADI) -> Path:
    return Path(str(md.distribution(name).locate_file("")))


def build_scratch(
    dst: Path, overrides: dict[str, bytes] | None = None, extra_dists: tuple[str, ...] = ()
) -> Path:
    """casadi's files as symlinks under dst, `overrides` (RECORD path -> content) as real files,
    casadi's dist-info and those of `extra_dists` copied. Returns dst (a folder for PYTHONPATH)."""
    overrides = dict(overrides or {})
    for name in (CASADI, *extra_dists):
        dist = md.distribution(name)
        site = Path(str(dist.locate_file("")))
        for f in dist.files or []:
            rel = str(f)
            target = dst / rel
            if target.exists() or target.is_symlink():
                continue
            top = rel.split("/", 1)[0]
            if name != CASADI and not top.endswith(".dist-info"):
                continue  # of the other packages only their RECORD matters
            target.parent.mkdir(parents=True, exist_ok=True)
            if rel in overrides:
                target.write_bytes(overrides.pop(rel))
            elif top.endswith(".dist-info"):
                shutil.copy2(site / rel, target)
            elif (site / rel).exists():
                target.symlink_to(site / rel)
    for rel, data in overrides.items():  # files only the override set has
        (dst / rel).parent.mkdir(parents=True, exist_ok=True)
        (dst / rel).write_bytes(data)
    return dst


def _uv_cache_dirs() -> Iterator[Path]:
    if os.environ.get("UV_CACHE_DIR"):
        yield Path(os.environ["UV_CACHE_DIR"])
    uv = Path(sys.executable).parent / "uv"
    if uv.exists():
        r = subprocess.run([str(uv), "cache", "dir"], capture_output=True, text=True, check=False)
        if r.returncode == 0 and r.stdout.strip():
            yield Path(r.stdout.strip())
    yield Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "uv"


def _wheel_reader(path: Path):
    zf = zipfile.ZipFile(path)
    names = set(zf.namelist())

    def read(rel: str) -> bytes | None:
        for n in names:
            if n == rel or (".data/" in n and n.split(".data/", 1)[1].split("/", 1)[-1] == rel):
                return zf.read(n)
        return None

    return read


def _unpacked_reader(root: Path):
    def read(rel: str) -> bytes | None:
        for cand in [root / rel, *root.glob(f"*.data/*/{rel}")]:
            if cand.is_file():
                return cand.read_bytes()
        return None

    return read


def acados_casadi_copies() -> tuple[dict[str, bytes] | None, str]:
    """comma-deps-acados' files under casadi/ (path -> content) from offline sources, or None
    and the reason."""
    try:
        dist = md.distribution(ACADOS)
    except md.PackageNotFoundError:
        return None, f"{ACADOS} is not installed"
    files = dist.files or []
    want = {str(f): f.hash.value for f in files if str(f).startswith("casadi/") and f.hash}
    if not want:
        return None, f"{ACADOS} {dist.version} ships no casadi/ files any more"
    readers = []
    if os.environ.get("MASC_ACADOS_WHEEL"):
        readers.append(("MASC_ACADOS_WHEEL", _wheel_reader(Path(os.environ["MASC_ACADOS_WHEEL"]))))
    info = f"comma_deps_acados-{dist.version}.dist-info"
    seen = set()
    for cache in _uv_cache_dirs():
        for di in sorted(cache.glob(f"archive-v*/*/{info}")):
            if di.parent not in seen:
                seen.add(di.parent)
                readers.append((str(di.parent), _unpacked_reader(di.parent)))
    for _where, read in readers:
        got = {}
        for rel, h in want.items():
            data = read(rel)
            if data is None or b64_sha256(data) != h:
                break
            got[rel] = data
        else:
            return got, ""
    return None, (
        f"no offline copy of {ACADOS} {dist.version}'s files (set MASC_ACADOS_WHEEL to its wheel, "
        f"or install once with uv so that its cache holds it; looked in {len(readers)} places)"
    )


def acados_overwritten_site(tmp_path_factory) -> Path:
    """The bad state of issue 12: casadi 3.8's folder with comma-deps-acados' copies over it, and
    both dist-infos next to it, as in a site-packages where acados was written last."""
    files, why = acados_casadi_copies()
    if files is None:
        pytest.skip(why)
    return build_scratch(tmp_path_factory.mktemp("acados_over_casadi"), files, (ACADOS,))


def scratch_env(site: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(REPO)])
    return env
