"""`masc certs`: the lab's certificate authority and one certificate per process identity
(masc.runtime.security describes the folder). Keys are ECDSA P-256, certificates valid for
VALID_DAYS; the router's certificate names the addresses clients connect to (``--host``).

    masc certs --out DIR [--host 10.0.0.1 ...]   a new CA and every identity's certificate
    masc certs --out DIR --identity NAME         one more certificate from the existing CA
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from masc.lab.processes import PROCESSES
from masc.runtime.processes import PROFILES_DIR, load_profile
from masc.runtime.security import ROUTER, identities
from masc.runtime.timebase import FOLLOWER_PREFIX

#: programs that open a bus session of their own outside the process table
OTHER_IDENTITIES = ("demo",)


def profile_hosts() -> list[str]:
    """Every host name of the deployment profiles (each host's clock follower has its own
    identity)."""
    return sorted({h for p in PROFILES_DIR.glob("*.yaml") for h in load_profile(p).hosts})


#: validity of the lab's certificates (a study's length and more; renew with `masc certs`)
VALID_DAYS = 825
DEFAULT_HOSTS = ("127.0.0.1", "localhost")


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def make_ca(out: Path, name: str = "MASC lab CA") -> tuple[x509.Certificate, Any]:
    """A new lab CA in `out` (ca.pem, ca-key.pem); refuses to replace an existing one."""
    out.mkdir(parents=True, exist_ok=True)
    if (out / "ca.pem").exists():
        raise FileExistsError(
            f"{out / 'ca.pem'} exists: a lab has one CA (delete it to start over)"
        )
    key = _key()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(key, hashes.SHA256())
    )
    _write_key(out / "ca-key.pem", key)
    _write_cert(out / "ca.pem", cert)
    return cert, key


def load_ca(out: Path) -> tuple[x509.Certificate, Any]:
    cert = x509.load_pem_x509_certificate((out / "ca.pem").read_bytes())
    key = serialization.load_pem_private_key((out / "ca-key.pem").read_bytes(), password=None)
    return cert, key


def issue(out: Path, identity: str, hosts: Sequence[str] = DEFAULT_HOSTS) -> Path:
    """A certificate for one process identity, signed by the lab CA of `out`. The router's also
    serves (its subject alternative names: `hosts`, the addresses clients connect to)."""
    ca_cert, ca_key = load_ca(out)
    key = _key()
    now = dt.datetime.now(dt.UTC)
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
    sans: list[x509.GeneralName] = [x509.DNSName(identity.replace("_", "-"))]
    if identity == ROUTER:
        usages.append(ExtendedKeyUsageOID.SERVER_AUTH)
        for h in hosts:
            try:
                sans.append(x509.IPAddress(ipaddress.ip_address(h)))
            except ValueError:
                sans.append(x509.DNSName(h))
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, identity)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    folder = out / identity
    _write_key(folder / "key.pem", key)
    _write_cert(folder / "cert.pem", cert)
    return folder


def make_lab_pki(
    out: Path, names: Iterable[str] | None = None, hosts: Sequence[str] = DEFAULT_HOSTS
) -> list[str]:
    """A lab CA and a certificate for the router and for every identity; returns the identities."""
    make_ca(out)
    table = [e.bus_name for e in PROCESSES]
    clocks = [FOLLOWER_PREFIX + h for h in profile_hosts()]  # a clock follower per lab host
    ids = [ROUTER, *identities([*table, *clocks, *OTHER_IDENTITIES, *(names or ())])]
    for i in ids:
        issue(out, i, hosts)
    return ids


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc certs", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="the lab PKI folder")
    ap.add_argument("--host", action="append", default=[],
                    help="an address or name clients use for the router (repeat)")  # fmt: skip
    ap.add_argument("--identity", action="append", default=[],
                    help="one more identity's certificate from the CA (repeat)")  # fmt: skip
    a = ap.parse_args(argv)
    out = Path(a.out)
    hosts = [*DEFAULT_HOSTS, *a.host]
    try:
        if a.identity:
            if not (out / "ca.pem").exists():
                raise FileNotFoundError(f"no lab CA in {out}: run masc certs --out {out} first")
            for i in a.identity:
                print(f"issued {issue(out, i, hosts) / 'cert.pem'}")
            return 0
        ids = make_lab_pki(out, hosts=hosts)
    except (FileExistsError, FileNotFoundError) as exc:
        print(f"masc certs: {exc}", file=sys.stderr)
        return 2
    print(f"lab CA {out / 'ca.pem'}; {len(ids)} certificates: {', '.join(ids)}")
    print(f"copy {out / 'ca.pem'} and each host's identities to that host; keep ca-key.pem here")
    return 0


if __name__ == "__main__":
    sys.exit(main())
