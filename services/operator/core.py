"""Operator core: validates partial gait updates and keeps the effective GaitParams. No I/O."""

from __future__ import annotations

import dataclasses

from shared.messages import GaitParams, decode_patch


class OperatorCore:
    """Holds the effective gait; a request is applied whole or rejected whole."""

    def __init__(self, initial: GaitParams | None = None) -> None:
        self.gait = initial or GaitParams()

    def apply_request(self, payload: bytes) -> GaitParams:
        """Apply a partial update (JSON or msgpack); raises MessageError and changes nothing."""
        fields = decode_patch(payload, GaitParams)
        self.gait = dataclasses.replace(self.gait, **fields)
        return self.gait
