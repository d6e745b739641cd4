#!/usr/bin/env python3
"""Decode frames written by the Rust encoder with cantools, the reference DBC tool.

Usage: python3 tests/cantools_check.py DBC FRAMES

DBC is loaded with strict=True; any Python warning or any log record of level WARNING or
above from cantools while loading or decoding is an error. FRAMES holds one frame per line,
`<29-bit id in hex> <payload in hex>`. Prints a JSON list to stdout, one object per frame:
{"id": int, "name": str, "signals": {signal: physical value}}, enum signals as numbers.
Exit status: 0 ok, 1 a frame failed to decode, 2 usage, 3 cantools missing, 4 a warning.
"""

import json
import logging
import sys
import warnings


class _FailOnWarning(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records = []

    def emit(self, record):
        self.records.append(self.format(record))


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import cantools
    except ImportError as e:
        print(f"cantools is not installed ({e}): pip install cantools==45.1.0", file=sys.stderr)
        return 3

    warnings.simplefilter("error")
    handler = _FailOnWarning()
    logging.getLogger("cantools").addHandler(handler)

    db = cantools.database.load_file(argv[1], strict=True)
    out = []
    with open(argv[2], encoding="ascii") as f:
        for line_no, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            id_hex, data_hex = line.split()
            frame_id = int(id_hex, 16)
            data = bytes.fromhex(data_hex)
            try:
                msg = db.get_message_by_frame_id(frame_id, force_extended_id=True)
                signals = msg.decode(data, decode_choices=False, scaling=True)
            except Exception as e:  # noqa: BLE001 - report any decode failure with its frame
                print(f"line {line_no}: {id_hex}#{data_hex}: {e!r}", file=sys.stderr)
                return 1
            out.append({"id": frame_id, "name": msg.name, "signals": signals})

    if handler.records:
        for r in handler.records:
            print(f"cantools warning: {r}", file=sys.stderr)
        return 4
    json.dump({"cantools_version": cantools.__version__, "frames": out}, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
