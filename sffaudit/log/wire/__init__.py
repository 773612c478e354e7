"""Protobuf wire format of the recording's hot messages, written and read without protobuf.

Encoders write exactly the bytes of `msg.SerializeToString(deterministic=True)` (protobuf's
upb backend) for `sffaudit.ActorStates`, `sffaudit.TrafficLights` (`step_bytes`, one numba call
per step) and `sffaudit.Decision` (`decision_bytes`, struct): fields in field-number order,
optional scalars always written, varints (negative int64/int32 as 10-byte two's complement,
`sint32` zigzag), packed repeated fields as tag + length + payload, empty repeated fields
omitted, map entries in upb's order. The schema (proto/sffaudit.proto) is unchanged; codec.py
keeps the protobuf encoders as the reference (tests/log/test_wire_encoding.py).

Decoders read many payloads of one channel at once: `scan_states` the concatenated ActorStates
into numpy columns, `scan_decisions` the Decision fields, strings and terms. They accept only
the fields of the schema in the wire types protobuf writes and return None otherwise, so the
caller parses with protobuf (logs of other tools, damaged bytes; tests/log/test_wire_decoding.py).

Kernels with explicit signatures reject other dtypes and layouts with a TypeError at dispatch,
which the wrappers answer with None (the caller then takes protobuf: same bytes, same errors);
numba raises ValueError instead for an empty list.
The kernels share the primitives of `primitives.py` across files: `sffaudit.jit` keys numba's
cache by a hash of all our sources, so a cached kernel never keeps a stale helper.

Modules: `primitives` (varints, packed fields, raw bytes), `states` (ActorStates and
TrafficLights), `decision` (Decision).
"""

from sffaudit.log.wire.decision import decision_bytes, scan_decisions, upb_map_order
from sffaudit.log.wire.states import lights_bytes, scan_states, states_bytes, step_bytes

__all__ = [
    "decision_bytes",
    "lights_bytes",
    "scan_decisions",
    "scan_states",
    "states_bytes",
    "step_bytes",
    "upb_map_order",
]
