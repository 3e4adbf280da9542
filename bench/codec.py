"""The message codec per message kind: encode, decode with the one-pass array check (what every
service runs), and decode field by field (the path that names what is wrong in a bad payload).

    python -m bench.codec [--repeats 2000]

Messages are real ones from the walking system in one process (state, plan, command, latent);
best of 7 rounds of ``--repeats`` each, on one core.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from bench.common import pin_to_one_core, save
from vaeloco.loops import vae_loop
from vaeloco.shared import messages


def best_us(function: Callable[[], object], repeats: int, rounds: int = 7) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeats):
            function()
        best = min(best, (time.perf_counter() - start) / repeats)
    return 1e6 * best


def sample_messages() -> dict[str, messages.Message]:
    loop = vae_loop("anymal_b")
    loop.request(amplitude=loop.planner.latent.drive_amplitude, swing_s=0.25)
    for _ in range(100):
        tick = loop.step()
    return {"RobotState": tick.state, "Plan": tick.plan, "JointCommand": tick.output.command}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    pin_to_one_core()
    rows = {}
    one_pass = messages._decode_wire_arrays
    for name, msg in sample_messages().items():
        payload, cls = messages.encode(msg), type(msg)
        encode_us = best_us(lambda m=msg: messages.encode(m), args.repeats)
        decode_us = best_us(lambda p=payload, c=cls: messages.decode(p, c), args.repeats)
        messages._decode_wire_arrays = lambda _cls, _obj: None  # force the per-field path
        try:
            per_field_us = best_us(lambda p=payload, c=cls: messages.decode(p, c), args.repeats)
        finally:
            messages._decode_wire_arrays = one_pass
        rows[name] = {"bytes": len(payload), "encode_us": encode_us, "decode_us": decode_us,
                      "decode_per_field_us": per_field_us}
        print(f"{name:12s} {len(payload):6d} B: encode {encode_us:6.1f} us, decode "
              f"{decode_us:6.1f} us (field by field {per_field_us:6.1f} us)")
    save("codec", rows)


if __name__ == "__main__":
    main()
