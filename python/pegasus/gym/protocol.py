"""The farm's messages, mirrored from ``crates/farm/src/protocol.rs``.

Layouts are pinned on both sides: ``header_layouts_are_pinned`` in Rust, and the
test suite compares everything here with Rust's, field by field: each structure's
size, alignment, type name and every field's offset and size, every kind, flag,
split, service name and limit (``layouts()``). iceoryx2 opens a service only if the type names, sizes and alignments
agree, so a drift is refused at once, not read wrongly.
"""

import ctypes

PROTOCOL_VERSION = 5
MAX_ASSIGNMENTS = 256
MAX_MESSAGE = 240
REVOKE = 1
# The reduction's coarsest pieces (``MAX_PIECE_LEVEL`` in ``crates/core/src/reduction.rs``).
MAX_PIECE_LEVEL = 14
# The probe scenarios' seed (``PROBE_SEED`` in ``crates/farm/src/protocol.rs``).
PROBE_SEED = 0x5EED_CAFE

TASK = "pegasus-farm/task"
REQUESTS = "pegasus-farm/requests"
RESULTS = "pegasus-farm/results"
WAKE_WORKERS = "pegasus-farm/wake-workers"
WAKE_COORDINATOR = "pegasus-farm/wake-coordinator"

# Request kinds.
EVALUATE, STOP, STATISTICS = 1, 2, 3
# Result kinds.
READY, HEARTBEAT, ERROR, JOINED, RAW_PAYOFFS, RAW_STATISTICS = 1, 3, 4, 6, 7, 8

# Scenario splits.
TRAINING, HELDOUT = 0, 1


class TaskHeader(ctypes.Structure):
    """The header of the task sample, whose payload is the task spec's JSON."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("run_id", ctypes.c_uint64),
        ("spin_nanos", ctypes.c_uint64),
        ("noise_budget", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "pegasus_farm::TaskHeader"


class Assignment(ctypes.Structure):
    """One range of scenarios for one worker slot."""

    _fields_ = [
        ("slot", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("start", ctypes.c_uint64),
        ("end", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "pegasus_farm::Assignment"


class RequestHeader(ctypes.Structure):
    """The header of a request sample, whose payload is K × dim parameters."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("run_id", ctypes.c_uint64),
        ("request_id", ctypes.c_uint64),
        ("batch_id", ctypes.c_uint64),
        ("seed", ctypes.c_uint64),
        ("split", ctypes.c_uint32),
        ("assignment_count", ctypes.c_uint32),
        ("scenario_count", ctypes.c_uint64),
        ("candidates", ctypes.c_uint64),
        ("dim", ctypes.c_uint64),
        ("piece_level", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("assignments", Assignment * MAX_ASSIGNMENTS),
    ]

    @staticmethod
    def type_name():
        return "pegasus_farm::RequestHeader"


class ResultHeader(ctypes.Structure):
    """The header of a result sample. Rust's holds a ``u128`` (the node id), which
    gives it alignment 16 and padding before it: mirrored by hand here, with a
    zero-length ``c_longdouble`` array for the alignment (``_align_`` needs 3.13)."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("run_id", ctypes.c_uint64),
        ("slot", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("request_id", ctypes.c_uint64),
        ("batch_id", ctypes.c_uint64),
        ("start", ctypes.c_uint64),
        ("end", ctypes.c_uint64),
        ("rows", ctypes.c_uint64),
        ("steps", ctypes.c_uint64),
        ("compute_nanos", ctypes.c_uint64),
        ("dim", ctypes.c_uint64),
        ("probe", ctypes.c_double * 2),
        ("_pad_node_id", ctypes.c_uint8 * 8),
        ("node_id_low", ctypes.c_uint64),
        ("node_id_high", ctypes.c_uint64),
        ("message_len", ctypes.c_uint32),
        ("message", ctypes.c_uint8 * MAX_MESSAGE),
        ("_align_16", ctypes.c_longdouble * 0),
    ]

    @staticmethod
    def type_name():
        return "pegasus_farm::ResultHeader"

    def set_node_id(self, value):
        self.node_id_low = value & 0xFFFFFFFFFFFFFFFF
        self.node_id_high = value >> 64

    def set_message(self, text):
        data = text.encode("utf-8")[:MAX_MESSAGE]
        # Cut at a character boundary, as Rust's set_message does.
        data = data.decode("utf-8", errors="ignore").encode("utf-8")
        ctypes.memmove(self.message, data, len(data))
        self.message_len = len(data)


def _fields(structure):
    """{field: [offset, size]} of a ctypes structure, padding left out; the node id's
    two halves as Rust's one ``u128``."""
    fields = {}
    for name, _ in structure._fields_:
        if name.startswith("_"):
            continue
        field = getattr(structure, name)
        fields[name] = [field.offset, field.size]
    if "node_id_low" in fields:
        low = fields.pop("node_id_low")
        high = fields.pop("node_id_high")
        fields["node_id"] = [low[0], low[1] + high[1]]
    return fields


def layouts():
    """Everything the two sides share, for the test suite to compare with Rust's:
    each header's size, alignment, type name and every field's offset and size, the
    message kinds, flags, splits, service names and limits."""
    structures = {
        s.__name__: {
            "size": ctypes.sizeof(s),
            "align": ctypes.alignment(s),
            "type_name": s.type_name(),
            "fields": _fields(s),
        }
        for s in (TaskHeader, Assignment, RequestHeader, ResultHeader)
    }
    return {
        "structures": structures,
        "request_kinds": {"EVALUATE": EVALUATE, "STOP": STOP, "STATISTICS": STATISTICS},
        "result_kinds": {
            "READY": READY,
            "HEARTBEAT": HEARTBEAT,
            "ERROR": ERROR,
            "JOINED": JOINED,
            "RAW_PAYOFFS": RAW_PAYOFFS,
            "RAW_STATISTICS": RAW_STATISTICS,
        },
        "splits": {"TRAINING": TRAINING, "HELDOUT": HELDOUT},
        "services": {
            "TASK": TASK,
            "REQUESTS": REQUESTS,
            "RESULTS": RESULTS,
            "WAKE_WORKERS": WAKE_WORKERS,
            "WAKE_COORDINATOR": WAKE_COORDINATOR,
        },
        "constants": {
            "PROTOCOL_VERSION": PROTOCOL_VERSION,
            "MAX_ASSIGNMENTS": MAX_ASSIGNMENTS,
            "MAX_MESSAGE": MAX_MESSAGE,
            "MAX_PIECE_LEVEL": MAX_PIECE_LEVEL,
            "PROBE_SEED": PROBE_SEED,
            "REVOKE": REVOKE,
        },
    }
