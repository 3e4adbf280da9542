"""Who may do what on the Zenoh network: identities, their credential files, and the ACL.

Every process authenticates with Zenoh's user/password mechanism (``transport/auth/usrpwd``):
each service as its own name, people and tools (``vaeloco gait``, ``push``, ``reset``,
zenoh-cli) as :data:`USER`. The router checks the password against its dictionary file and
applies one ACL (``access_control``, default deny) to every message that crosses it:

* a key is put only by the service that owns it: ``sim/state`` by the sim, ``planner/plan`` and
  ``planner/latent`` by the planner, ``wbc/command`` by the WBC, ``operator/gait`` by the operator
  (which alone answers queries on it), ``monitor/elbo|event|override`` by the monitor, and
  ``<service>/stats``, ``<service>/error``, ``<service>/tick`` (lockstep) and the
  ``<service>/alive`` and ``<service>/lockstep`` tokens by that service;
* the user puts ``operator/gait/set``, ``sim/push`` and ``sim/reset``; the scenario (a scripted
  user) ``operator/gait/set`` and ``sim/push``;
* every identity may subscribe to and query every ``vaeloco/**`` key (reading changes nothing;
  the recorder and the live view read everything), and the router delivers to them;
* everything else is denied, and a process without valid credentials cannot connect at all.

Topology: services are clients of that one router, never peers. Zenoh's user/password check is
one-way (the accepting side verifies the opening side, never the reverse), so between two peers
only one side would know who the other is and an ACL on the other would deny everything; and a
peer listens, so a stranger could connect straight to it. A client listens nowhere: the only way
in is the router, which authenticates and filters. A stranger in client mode is refused at the
handshake; one in peer mode opens a session that reaches no one. The cost is one hop through the
router for every message instead of a direct peer link: ≈ 0.1 ms more at the median for
``sim/state`` on loopback, the ACL check itself not measurable against it, but 3-6x the sim's
deadline misses in real time on a loaded 2-core machine (BENCHMARKS.md). Peers with mutual TLS
(each end knows the other's certificate name) would keep direct links under the same ACL.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from vaeloco.shared.keys import PREFIX, SERVICES

USER = "user"  # the identity of people and tools
IDENTITIES = (*SERVICES, USER)
DICTIONARY_FILE = "dictionary.txt"  # the router's `user:password` lines
ROUTER_FILE = "router.json5"  # a zenohd configuration with the dictionary and the ACL

# What each identity puts (topics after `vaeloco/<robot>/`), besides a service's own
# stats and error keys (a service not listed, e.g. the recorder, puts only those).
PUTS: dict[str, tuple[str, ...]] = {
    "sim": ("sim/state", "sim/clock"),
    "planner": ("planner/plan", "planner/latent"),
    "wbc": ("wbc/command",),
    "operator": ("operator/gait",),
    "monitor": ("monitor/elbo", "monitor/event", "monitor/override"),
    "scenario": ("operator/gait/set", "sim/push"),
    USER: ("operator/gait/set", "sim/push", "sim/reset"),
}
QUERYABLES: dict[str, tuple[str, ...]] = {"operator": ("operator/gait",)}
READ_MESSAGES = ("declare_subscriber", "query", "liveliness_query",
                 "declare_liveliness_subscriber")
DELIVERED_MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply",
                      "declare_queryable", "liveliness_token", "liveliness_query",
                      "declare_liveliness_subscriber")


def _key(topic: str) -> str:
    return f"{PREFIX}/*/{topic}"


def _rule(rule_id: str, flow: str, messages: tuple[str, ...], keys: list[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": list(messages),
            "key_exprs": keys}


def access_control() -> dict[str, Any]:
    """The router's ``access_control`` section (one subject and one policy per identity)."""
    everything = [f"{PREFIX}/**"]
    rules = [_rule("read", "ingress", READ_MESSAGES, everything),
             _rule("deliver", "egress", DELIVERED_MESSAGES, everything)]
    subjects, policies = [], []
    for identity in IDENTITIES:
        own = ([] if identity == USER else
               [f"{identity}/stats", f"{identity}/error", f"{identity}/tick"])
        identity_rules = ["read", "deliver", f"{identity}-put"]
        rules.append(_rule(f"{identity}-put", "ingress", ("put",),
                           [_key(t) for t in (*PUTS.get(identity, ()), *own)]))
        if identity != USER:
            rules.append(_rule(f"{identity}-alive", "ingress", ("liveliness_token",),
                               [_key(f"{identity}/alive"), _key(f"{identity}/lockstep")]))
            identity_rules.append(f"{identity}-alive")
        if identity in QUERYABLES:
            rules.append(_rule(f"{identity}-queryable", "ingress", ("declare_queryable", "reply"),
                               [_key(t) for t in QUERYABLES[identity]]))
            identity_rules.append(f"{identity}-queryable")
        subjects.append({"id": identity, "usernames": [identity]})
        policies.append({"id": identity, "rules": identity_rules, "subjects": [identity]})
    rules = [r for r in rules if r["key_exprs"]]  # a put rule with no key is no rule
    names = {r["id"] for r in rules}
    for policy in policies:
        policy["rules"] = [r for r in policy["rules"] if r in names]
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def identity_file(directory: Path, identity: str) -> Path:
    """An identity's client configuration (its user and password; zenoh-cli's ``--config``)."""
    if identity not in IDENTITIES:
        raise ValueError(f"unknown identity {identity!r}: one of {IDENTITIES}")
    return Path(directory) / f"{identity}.json5"


def dictionary_file(directory: Path) -> Path:
    return Path(directory) / DICTIONARY_FILE


def read_login(directory: Path, identity: str) -> tuple[str, str]:
    """(user, password) of an identity, from its file."""
    path = identity_file(directory, identity)
    try:
        usrpwd = json.loads(path.read_text())["transport"]["auth"]["usrpwd"]
        return str(usrpwd["user"]), str(usrpwd["password"])
    except FileNotFoundError:
        raise ValueError(f"no credentials for {identity!r} in {directory} (make them with "
                         "`vaeloco credentials make DIR`)") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a vaeloco credentials file ({exc})") from None
