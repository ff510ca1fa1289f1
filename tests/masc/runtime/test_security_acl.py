"""The access control generated from the topic table: default deny; each identity may put exactly
where the table lets it publish; liveliness tokens only under its own name; the supervisor's
session (runner, launcher, supervisor) one identity."""

from __future__ import annotations

from masc.runtime.security import GROUPS, acl, identities, may_put
from schemas import TOPICS


def _policy_rules(conf: dict, identity: str) -> list[dict]:
    subjects = {s["id"] for s in conf["subjects"] if identity in s.get("cert_common_names", [])}
    names = {r for p in conf["policies"] if set(p["subjects"]) & subjects for r in p["rules"]}
    return [r for r in conf["rules"] if r["id"] in names]


def test_default_deny_and_puts_from_the_topic_table():
    conf = acl("masc", ["surveillance_page"])
    assert conf["enabled"] and conf["default_permission"] == "deny"
    for ident in identities(["surveillance_page"]):
        rules = _policy_rules(conf, ident)
        puts = {k for r in rules if "put" in r["messages"] and "ingress" in r["flows"]
                for k in r["key_exprs"]}  # fmt: skip
        members = GROUPS.get(ident, (ident,))
        want = {f"masc/{k}" for k, s in TOPICS.items() if any(s.may_publish(m) for m in members)}
        assert puts == want, ident
        alive = {k for r in rules if "liveliness_token" in r["messages"] and "ingress" in r["flows"]
                 for k in r["key_exprs"]}  # fmt: skip
        assert alive == {f"masc/alive/{m}/**" for m in members}, ident


def test_only_the_arbiter_puts_wheel_commands():
    assert [i for i in identities() if "wheel/command" in may_put(i)] == ["arbiter"]
    assert "autonomy/plan" in may_put("autonomy") and "autonomy/plan" not in may_put("workload")
    assert "trial/control" in may_put("runner")  # the supervisor's session speaks as the runner
    assert "system/processes" in may_put("runner")
