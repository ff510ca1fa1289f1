"""Security of the lab's links: Zenoh mutual TLS on every endpoint and Zenoh access control
generated from the topic table (default deny; only a topic's allowed publishers may put on it,
only a process itself may declare its liveliness token). Each process has its own certificate
from the lab CA (`masc certs`), its bus identity as the common name, so the router can tell the
arbiter from the autonomy on the same host. The codec's ``header.source`` check stays as the
second line: a process may claim any source in its header, but the router lets it put only
where its certificate allows.

A lab PKI folder (``masc certs --out DIR``):

    DIR/ca.pem                 the lab CA's certificate (every host gets it)
    DIR/ca-key.pem             its key (stays on the machine that makes certificates; 0600)
    DIR/<identity>/cert.pem    one per process identity (the router's also serves)
    DIR/<identity>/key.pem
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from schemas import TOPICS

ROUTER = "router"
#: the supervisor's one bus session speaks as the runner, the launcher and the supervisor: its
#: certificate (common name "runner") may put what the three may
GROUPS = {"runner": ("runner", "launcher", "supervisor")}
#: identities that publish but are not cores of the process table
CONTROL_IDENTITIES = ("runner", "experimenter_api", "estop")
#: the router's log target that records what access control refused (trace level)
ACL_LOG = "zenoh::net::routing::interceptor::access_control=trace"


def identities(extra: Iterable[str] = ()) -> list[str]:
    """The certificate identities: every publisher the topic table names (grouped as in GROUPS),
    plus `extra`."""
    grouped = {m for members in GROUPS.values() for m in members}
    named = {p for spec in TOPICS.values() for p in spec.publishers}
    names = {p for p in named if p != "*" and not p.endswith("_*")} - grouped
    return sorted(names | set(GROUPS) | set(CONTROL_IDENTITIES) | set(extra))


def may_put(identity: str) -> list[str]:
    """Topic keys a certificate of `identity` may put on."""
    members = GROUPS.get(identity, (identity,))
    return [k for k, s in TOPICS.items() if any(s.may_publish(m) for m in members)]


# -- Zenoh configuration ---------------------------------------------------------------------------

_PUBSUB_IN = ["put", "delete"]


def acl(namespace: str = "masc", names: Iterable[str] = ()) -> dict[str, Any]:
    """The router's access control, default deny, from the topic table: each topic may be put
    (ingress) only by the identities allowed to publish it; every identity of the lab (`names`
    and the table's publishers) may subscribe and receive; each may declare liveliness tokens
    only under its own name."""
    ids = identities(names)
    rules: list[dict[str, Any]] = [
        {
            "id": "everyone-reads",
            "permission": "allow",
            "messages": [
                "declare_subscriber",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            "flows": ["ingress", "egress"],
            "key_exprs": [f"{namespace}/**"],
        },
        {
            "id": "deliver",
            "permission": "allow",
            "messages": ["put", "delete", "liveliness_token"],
            "flows": ["egress"],
            "key_exprs": [f"{namespace}/**"],
        },
    ]
    policies: list[dict[str, Any]] = [
        {"rules": ["everyone-reads", "deliver"], "subjects": ["lab"]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "lab", "cert_common_names": ids}]
    for ident in ids:
        keys = [f"{namespace}/{k}" for k in may_put(ident)]
        rule_ids = []
        if keys:
            rules.append({"id": f"put-{ident}", "permission": "allow", "messages": _PUBSUB_IN,
                          "flows": ["ingress"], "key_exprs": keys})  # fmt: skip
            rule_ids.append(f"put-{ident}")
        members = GROUPS.get(ident, (ident,))
        rules.append({"id": f"alive-{ident}", "permission": "allow",
                      "messages": ["liveliness_token"], "flows": ["ingress"],
                      "key_exprs": [f"{namespace}/alive/{m}/**" for m in members]})  # fmt: skip
        rule_ids.append(f"alive-{ident}")
        subjects.append({"id": f"id-{ident}", "cert_common_names": [ident]})
        policies.append({"rules": rule_ids, "subjects": [f"id-{ident}"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def issued(pki: Path) -> list[str]:
    """The identities that have a certificate in the PKI folder (the router's excepted)."""
    return sorted(p.parent.name for p in pki.glob("*/cert.pem") if p.parent.name != ROUTER)


def router_config(pki: Path, namespace: str = "masc") -> dict:
    """Zenoh configuration of the lab router: mutual TLS only, access control on for every
    identity with a certificate in `pki` (what each may put: the topic table's say)."""
    if not (pki / ROUTER / "cert.pem").exists():
        raise FileNotFoundError(f"no router certificate in {pki} (make the lab's: masc certs)")
    return {
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tls": {
                    "root_ca_certificate": str(pki / "ca.pem"),
                    "enable_mtls": True,
                    "listen_private_key": str(pki / ROUTER / "key.pem"),
                    "listen_certificate": str(pki / ROUTER / "cert.pem"),
                    "close_link_on_expiration": True,
                },
            }
        },
        "access_control": acl(namespace, issued(pki)),
    }


def client_config(pki: Path, identity: str) -> dict:
    """Zenoh configuration of one process: its own certificate, the lab CA, TLS only."""
    folder = pki / identity
    if not (folder / "cert.pem").exists():
        raise FileNotFoundError(
            f"no certificate for {identity!r} in {pki} (make one: masc certs --out {pki} "
            f"--identity {identity})"
        )
    return {
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tls": {
                    "root_ca_certificate": str(pki / "ca.pem"),
                    "enable_mtls": True,
                    "connect_private_key": str(folder / "key.pem"),
                    "connect_certificate": str(folder / "cert.pem"),
                    "close_link_on_expiration": True,
                },
            }
        }
    }


def write_config(path: Path, conf: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(conf, indent=2))
    return path
