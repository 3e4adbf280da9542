"""``vaeloco credentials make DIR``: a random password for every identity, and the files that
use them (the ACL itself is :mod:`vaeloco.shared.zenoh_access`).

DIR gets, readable by its owner only:

* ``dictionary.txt``: ``identity:password`` lines, the router's dictionary;
* ``<identity>.json5``: that identity's client configuration (mode client, the router endpoint,
  no multicast, its user and password), what a service reads and what zenoh-cli takes as
  ``--config`` (``user.json5`` for people and tools);
* ``router.json5``: a zenohd configuration with the dictionary and the ACL, for a router that
  is not ``vaeloco router`` (the eclipse/zenoh container, which sees DIR at ``mount_path``).
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import tempfile
from pathlib import Path

from vaeloco.shared.zenoh_access import (
    DICTIONARY_FILE,
    IDENTITIES,
    ROUTER_FILE,
    USER,
    access_control,
    dictionary_file,
    identity_file,
)
from vaeloco.shared.zenoh_settings import DEFAULT_ROUTER_ENDPOINT

PASSWORD_BYTES = 24


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(path, 0o600)  # also when the file was there before


def client_config(user: str, password: str, connect: str) -> dict:
    return {"mode": "client", "connect": {"endpoints": [connect]},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"user": user, "password": password}}}}


def router_config(dictionary_path: str) -> dict:
    return {"mode": "router", "scouting": {"multicast": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_path}}},
            "access_control": access_control()}


def exists(directory: Path) -> bool:
    """DIR holds a complete set of credentials."""
    return dictionary_file(directory).is_file() and all(
        identity_file(directory, identity).is_file() for identity in IDENTITIES)


def make(directory: Path, connect: str = DEFAULT_ROUTER_ENDPOINT,
         mount_path: str | None = None) -> Path:
    """Write fresh credentials into ``directory`` (replacing any there); returns it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    os.chmod(directory, 0o700)
    passwords = {identity: secrets.token_urlsafe(PASSWORD_BYTES) for identity in IDENTITIES}
    _write_private(dictionary_file(directory),
                   "".join(f"{identity}:{pw}\n" for identity, pw in passwords.items()))
    for identity, password in passwords.items():
        _write_private(identity_file(directory, identity),
                       json.dumps(client_config(identity, password, connect), indent=2) + "\n")
    mounted = mount_path or str(directory.resolve())
    _write_private(directory / ROUTER_FILE, json.dumps(
        router_config(f"{mounted.rstrip('/')}/{DICTIONARY_FILE}"), indent=2) + "\n")
    return directory


def for_launch(directory: Path | None, connect: str) -> tuple[Path, bool]:
    """The credentials ``vaeloco up`` hands to its router and services: ``directory``'s (made
    there if it holds none), or fresh ones in a temporary folder. Returns (folder, temporary)."""
    if directory is None:
        return make(Path(tempfile.mkdtemp(prefix="vaeloco-credentials-")), connect), True
    if not exists(directory):
        make(directory, connect)
    return Path(directory), False


def remove(directory: Path) -> None:
    shutil.rmtree(directory, ignore_errors=True)


def user_hint(directory: Path, connect: str, robot: str) -> str:
    """What a person needs to reach a system that checks credentials."""
    user_file = identity_file(directory, USER)
    key = f"vaeloco/{robot}/operator/gait/set"
    return (f"access control on: your login is {user_file}\n"
            f"  zenoh --config {user_file} --connect {connect} put -k {key} "
            "-v '{\"swing_s\": 0.3}'\n"
            f"  VAELOCO_CREDENTIALS={directory} vaeloco gait set --connect {connect} "
            "--swing 0.3")
