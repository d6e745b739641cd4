#!/usr/bin/env python3
"""Analysis of the daemon and plant scenarios: candump -L logs decoded with the project's DBC.

Every frame of the lock-step exchange is placed in its cycle (SimSync.CycleIndex): the plant
sends its frames of cycle k (sensors, joystick, valve status), then SimSync k; the daemon
answers with ValveCmd, which the plant waits for, then its status frames, which may reach
the bus after the plant's next frames. So a frame of the daemon belongs to the cycle of its
last ValveCmd, any other frame to the cycle of the next SimSync.

Usage: analyze.py --dbc DBC COMMAND ARGS [+ COMMAND ARGS ...]

Commands (each prints its figures; exit status 1 = the check failed, with the reason):

  count LOG MESSAGE SIGNAL VALUE [--min N]  at least N frames with SIGNAL = VALUE
  valvecmds LOG [--out F] [--exclude F]  the ValveCmd payloads in order, one hex a line
  cycles LOG [--trailing K] [--claim-cycles N]
                                every SimSync cycle has exactly one ValveCmd, but the N (25)
                                from the daemon's Address Claimed none; K more at the end
  tracking LOG TRACE CONFIG     tracking over the Feed phase, on the plant's true state
                                (figures by `sheetpilerd metrics`, $VCAN_BIN_DIR/sheetpilerd)
  events LOG MESSAGE...         decoded MESSAGE frames with their cycle, one a line
  first-zero-after-release LOG  the first ValveCmd after the first joystick release is zero
  fault LOG --code N (--silent MESSAGE | --from-cycle C) [--max-cycles K]
                                zero current after a fault, DaemonStatus and DM1 name it
  driver-timeout LOG --max-cycles K   the valve driver zeroes after the last ValveCmd
  link LOG                      link down/up: zero until enable is released and re-pressed
  last-from LOG --source SA     the last frame from SA is a zero ValveCmd, counter advanced
  latency LOG --label NAME [--out F] [--min-answered X]
                                SimSync -> ValveCmd by the log's receive stamps: p50, p90,
                                p99, max; at least X (0.99) of the cycles answered in order
"""

import argparse
import json
import math
import os
import subprocess
import sys

import cantools

# The bounds for the nominal stroke (grip point off the line, orientation error),
# judged over the Feed phase on the plant's true state (the figures: `sheetpilerd metrics`).
LATERAL_MAX_M = 0.020
LATERAL_RMS_M = 0.005
ORIENTATION_MAX_DEG = 0.15
ORIENTATION_RMS_DEG = 0.05


def read_log(path):
    """(can id, data bytes) of every frame of a candump -L log, in order, and each frame's
    receive stamp in s (candump's "(seconds.micros)"; None where a line has none)."""
    frames = []
    times = []
    with open(path, encoding="ascii") as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            ident, data = parts[2].split("#", 1)
            frames.append((int(ident, 16), bytes.fromhex(data)))
            try:
                times.append(float(parts[0].strip("()")))
            except ValueError:
                times.append(None)
    return frames, times


class Bus:
    """A log's frames with their cycle, decoding only the messages asked for."""

    def __init__(self, db, path):
        self.db = db
        self.ids = {m.name: m.frame_id for m in db.messages}
        self.frames, self.times = read_log(path)
        sync_id = self.ids["SimSync"]
        cmd_id = self.ids["ValveCmd"]
        daemon_sa = cmd_id & 0xFF
        self.cycle_of = []
        self.decoded = {}
        cycle = -1
        # The daemon's other frames of a cycle (DaemonStatus, DM1 ...) follow its ValveCmd,
        # and on vcan they may reach the bus after the plant's next SimSync (the plant waits
        # for ValveCmd only): they belong to the cycle of the daemon's last ValveCmd.
        daemon_cycle = -1
        for ident, data in self.frames:
            if ident == sync_id and len(data) == 8:
                cycle = int.from_bytes(data[0:4], "little")
            if ident == cmd_id:
                daemon_cycle = cycle
            self.cycle_of.append(daemon_cycle if ident & 0xFF == daemon_sa else cycle)
        # The plant's frames of a cycle (sensors, joystick, valve status) and anything else on
        # the bus come before its SimSync: they belong to the cycle of the next SimSync.
        following = cycle + 1
        for k in range(len(self.frames) - 1, -1, -1):
            ident, data = self.frames[k]
            if ident == sync_id and len(data) == 8:
                following = self.cycle_of[k]
            elif ident & 0xFF != daemon_sa:
                self.cycle_of[k] = following

    def messages(self, name):
        """(index, cycle, decoded signals) of every frame of message NAME that decodes."""
        if name not in self.decoded:
            self.decoded[name] = self._decode(name)
        return self.decoded[name]

    def _decode(self, name):
        ident = self.ids[name]
        out = []
        for i, (fid, data) in enumerate(self.frames):
            if fid != ident:
                continue
            try:
                sig = self.db.decode_message(fid, data, decode_choices=False)
            except Exception:  # a wrong length or a malformed frame: not this message
                continue
            out.append((i, self.cycle_of[i], sig))
        return out

    def payloads(self, name):
        ident = self.ids[name]
        return [data.hex().upper() for fid, data in self.frames if fid == ident]


def cmd_counter(sig):
    """A ValveCmd's rolling counter in either integrity layout (IntegrityLayout 0, the crc8
    profile: E2eCounter; 1, xbr and spn4206-4207: MessageCounter)."""
    return sig["E2eCounter"] if sig["IntegrityLayout"] == 0 else sig["MessageCounter"]


# The ValveCmd counter wraps after this many values: 16 in the crc8 and xbr profiles (the
# suite runs the default crc8), 8 in spn4206-4207.
VALVE_COUNTER_MODULUS = 16


def is_zero_cmd(sig):
    """A ValveCmd with all currents 0 and all channels disabled (either layout's enables)."""
    enable = "EnableFlag" if sig["IntegrityLayout"] == 0 else "Enable"
    return all(sig[f"{c}Current"] == 0 for c in ("Boom", "Arm", "Tilt")) and all(
        sig[f"{c}{enable}"] == 0 for c in ("Boom", "Arm", "Tilt")
    )


def cmd_valvecmds(bus, args):
    """The ValveCmd payloads in order (to --out), leaving out those listed in --exclude."""
    exclude = set()
    if args.exclude:
        with open(args.exclude, encoding="ascii") as f:
            exclude = {line.strip().upper() for line in f if line.strip()}
    out = [p for p in bus.payloads("ValveCmd") if p not in exclude]
    text = "".join(p + "\n" for p in out)
    if args.out:
        with open(args.out, "w", encoding="ascii") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_cycles(bus, args):
    """Every SimSync cycle answered by exactly one ValveCmd, except the --claim-cycles from
    the cycle of the daemon's Address Claimed on, which carry none (J1939-81: nothing but the
    claim for 250 ms); the last --trailing ValveCmd frames (the safe-state frame sent when
    the daemon stops) are checked apart: zero, and each with the counter advanced by one."""
    syncs = [c for _, c, _ in bus.messages("SimSync")]
    cmds = bus.messages("ValveCmd")
    trailing = cmds[len(cmds) - args.trailing:] if args.trailing else []
    cmds = cmds[: len(cmds) - args.trailing]
    per_cycle = {}
    for _, c, _ in cmds:
        per_cycle[c] = per_cycle.get(c, 0) + 1
    # The claim's cycle: that of the last SimSync before the daemon's first Address Claimed.
    claims = bus.messages("AddressClaimed")
    sync_at = [i for i, _, _ in bus.messages("SimSync")]
    claim_cycle = None
    if claims:
        before = [c for i, c in zip(sync_at, syncs) if i < claims[0][0]]
        claim_cycle = before[-1] if before else (syncs[0] if syncs else 0)
    quiet = set()
    if claim_cycle is not None and args.claim_cycles:
        quiet = set(range(claim_cycle, claim_cycle + args.claim_cycles))

    def expected(c):
        return 0 if c in quiet else 1

    bad = [(c, per_cycle.get(c, 0)) for c in syncs if per_cycle.get(c, 0) != expected(c)]
    # vcan hands a frame to each receiving socket from the softirq of the sender's CPU, so
    # a logger can see the daemon's answer to SimSync k before SimSync k itself when plant
    # and daemon run on different CPUs (seen under the foreign-frame flood). Such an
    # inversion shows as two adjacent cycles with one frame too many and one too few (2 and
    # 0; 1 and 0 at the end of the claim): counted, not a failure; the plant's own count of
    # obeyed commands is the check that every cycle was answered.
    inverted = []
    rest = []
    k = 0
    while k < len(bad):
        if (k + 1 < len(bad) and bad[k + 1][0] == bad[k][0] + 1
                and sorted((bad[k][1] - expected(bad[k][0]), bad[k + 1][1] - expected(bad[k + 1][0]))) == [-1, 1]):
            inverted.append(bad[k][0])
            k += 2
        else:
            rest.append(bad[k])
            k += 1
    bad = rest
    if args.claim_cycles:
        if claim_cycle is None:
            print("FAIL: no Address Claimed from the daemon in the log")
        else:
            print(f"the daemon's Address Claimed in cycle {claim_cycle}: no ValveCmd expected in cycles "
                  f"{claim_cycle}-{claim_cycle + args.claim_cycles - 1}")
    sync_set = set(syncs)
    outside = sum(n for c, n in per_cycle.items() if c not in sync_set)
    print(f"SimSync cycles: {len(syncs)}, ValveCmd frames answering them: {len(cmds)}")
    print(f"cycles without exactly one ValveCmd: {len(bad)}")
    print(f"logged out of order (ValveCmd of cycle k+1 before SimSync k+1, or back): "
          f"{len(inverted)} {inverted[:10]}")
    for c, n in bad[:10]:
        print(f"  cycle {c}: {n} ValveCmd frames")
    print(f"ValveCmd frames outside a SimSync cycle: {outside}")
    failed = bool(bad) or outside > 0 or (args.claim_cycles > 0 and claim_cycle is None)
    counter = cmd_counter(cmds[-1][2]) if cmds else None
    for _, _, s in trailing:
        ok = (is_zero_cmd(s) and counter is not None
              and cmd_counter(s) == (counter + 1) % VALVE_COUNTER_MODULUS)
        print(f"{'ok' if ok else 'FAIL'}: trailing ValveCmd zero={is_zero_cmd(s)} counter "
              f"{cmd_counter(s)} after {counter}")
        failed |= not ok
        counter = cmd_counter(s)
    return 1 if failed else 0


def sheetpilerd():
    """The daemon binary under test: $SHEETPILERD, else $VCAN_BIN_DIR/sheetpilerd (the suite
    exports VCAN_BIN_DIR, see run and lib.sh)."""
    path = os.environ.get("SHEETPILERD")
    if not path:
        path = os.path.join(os.environ.get("VCAN_BIN_DIR", "target/debug"), "sheetpilerd")
    return path


def cmd_tracking(_bus, args):
    """Tracking over the Feed phase on the plant's true state. The figures come from
    `sheetpilerd metrics` (sheetpiler_core::metrics, the code simulate and the pile log use):
    the window from the first to the last cycle whose DaemonStatus says Feed with a non-zero
    feed rate, the line through the grip point at its first cycle, at θd of the config."""
    cmd = [sheetpilerd(), "metrics", "--json", "--log", args.log, "--trace", args.trace,
           "--config", args.config]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        print(f"FAIL: {' '.join(cmd)} exited with {proc.returncode}: {proc.stderr.strip()}")
        return 1
    report = json.loads(proc.stdout)
    if report["feed_window"] is None:
        print("the daemon never fed")
        return 1
    truth = report["truth"]
    if not truth or truth["samples"] == 0:
        print("no trace row in a Feed cycle")
        return 1
    figures = [
        ("grip point off the line, max (mm)", truth["lateral_max_m"] * 1e3, LATERAL_MAX_M * 1e3),
        ("grip point off the line, RMS (mm)", truth["lateral_rms_m"] * 1e3, LATERAL_RMS_M * 1e3),
        ("orientation error, max (deg)", math.degrees(truth["orientation_max_rad"]),
         ORIENTATION_MAX_DEG),
        ("orientation error, RMS (deg)", math.degrees(truth["orientation_rms_rad"]),
         ORIENTATION_RMS_DEG),
    ]
    first, last = report["feed_window"]
    print(f"Feed phase: {truth['samples']} cycles ({first}..{last}), fed {truth['fed_m']:.3f} m "
          f"along the line (sheetpilerd metrics)")
    failed = 0
    for what, value, bound in figures:
        ok = value <= bound
        failed += not ok
        print(f"{'ok' if ok else 'FAIL'}: {what} = {value:.4f} (bound {bound})")
    m = report["measured"]
    print(f"as the daemon measured it: {m['samples']} cycles, off the line max "
          f"{m['lateral_max_m'] * 1e3:.2f} mm, RMS {m['lateral_rms_m'] * 1e3:.2f} mm; orientation "
          f"max {math.degrees(m['orientation_max_rad']):.3f}°, RMS "
          f"{math.degrees(m['orientation_rms_rad']):.3f}°")
    return 1 if failed else 0


def cmd_events(bus, args):
    rows = []
    for name in args.message:
        rows += [(i, c, name, s) for i, c, s in bus.messages(name)]
    for _, c, name, s in sorted(rows, key=lambda r: r[0]):
        print(f"{c} {name} " + " ".join(f"{k}={v}" for k, v in s.items()))
    return 0


def cmd_first_zero_after_release(bus, _args):
    """The first ValveCmd after the first Joystick frame with Button1 released (after it was
    pressed) must be zero."""
    pressed = False
    release_i = None
    for i, c, s in bus.messages("Joystick"):
        if s["Button1"] == 1:
            pressed = True
        elif pressed and s["Button1"] == 0:
            release_i, release_c = i, c
            break
    if release_i is None:
        print("no release of Button1 after a press in the log")
        return 1
    before = [s for i, _, s in bus.messages("ValveCmd") if i < release_i]
    after = [(c, s) for i, c, s in bus.messages("ValveCmd") if i > release_i]
    if not after:
        print("no ValveCmd after the release")
        return 1
    c, s = after[0]
    driving = bool(before) and not is_zero_cmd(before[-1])
    print(f"release in cycle {release_c}; ValveCmd before it driving: {driving}; "
          f"first ValveCmd after it (cycle {c}): "
          + " ".join(f"{k}={v}" for k, v in s.items()))
    if not driving:
        print("the valves were not driven before the release: nothing to check")
        return 1
    return 0 if is_zero_cmd(s) else 1


SPN_BASE = 520192
# ValveStatus.DriverState Timeout and ReasonCode CommandTimeout (DBC value tables).
DRIVER_TIMEOUT = 2
REASON_COMMAND_TIMEOUT = 1


def cmd_driver_timeout(bus, args):
    """After the last ValveCmd (a driving one), the valve driver reports measured currents 0,
    DriverState Timeout and ReasonCode CommandTimeout within --max-cycles, and keeps them."""
    cmds = bus.messages("ValveCmd")
    if not cmds:
        print("no ValveCmd in the log")
        return 1
    last_i, last_c, last = cmds[-1]
    failed = False
    if is_zero_cmd(last):
        print(f"FAIL: the last ValveCmd (cycle {last_c}) is zero: the valves were not driven")
        failed = True

    def off(s):
        return (all(s[f"{c}CurrentMeasured"] == 0 for c in ("Boom", "Arm", "Tilt"))
                and s["DriverState"] == DRIVER_TIMEOUT and s["ReasonCode"] == REASON_COMMAND_TIMEOUT)

    after = [(c, s) for i, c, s in bus.messages("ValveStatus") if i > last_i]
    first = next(((k, c) for k, (c, s) in enumerate(after) if off(s)), None)
    if first is None:
        print(f"FAIL: no ValveStatus with currents 0, Timeout, CommandTimeout after cycle {last_c}")
        return 1
    k, c = first
    delay = c - last_c
    ok = delay <= args.max_cycles
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: last ValveCmd in cycle {last_c}; driver off with "
          f"CommandTimeout in cycle {c}: {delay} cycles (limit {args.max_cycles})")
    if after[:k]:
        c0, s0 = after[k - 1]
        print(f"  ValveStatus before (cycle {c0}): " + " ".join(f"{n}={v}" for n, v in s0.items()))
    relapse = [c2 for c2, s2 in after[k:] if not off(s2)]
    if relapse:
        print(f"FAIL: the driver left the timeout state in cycle {relapse[0]}")
        failed = True
    print(f"ValveStatus frames after the timeout: {len(after) - k}, last in cycle {after[-1][0]}")
    return 1 if failed else 0


def cmd_last_from(bus, args):
    """The last frame from --source is a zero ValveCmd whose counter is one more than the
    ValveCmd before it, which was driving."""
    sa = int(args.source, 16)
    mine = [(i, fid) for i, (fid, _) in enumerate(bus.frames) if fid & 0xFF == sa]
    if not mine:
        print(f"no frame from source address {args.source}")
        return 1
    last_i, last_id = mine[-1]
    if last_id != bus.ids["ValveCmd"]:
        print(f"FAIL: the last frame from {args.source} is {last_id:08X}, not ValveCmd")
        return 1
    cmds = [(i, c, s) for i, c, s in bus.messages("ValveCmd")]
    (_, c_prev, prev), (_, c_last, last) = cmds[-2], cmds[-1]
    ok_zero = is_zero_cmd(last)
    ok_counter = cmd_counter(last) == (cmd_counter(prev) + 1) % VALVE_COUNTER_MODULUS
    driving = not is_zero_cmd(prev)
    print(f"{'ok' if ok_zero else 'FAIL'}: last ValveCmd (after cycle {c_last}) zero: {ok_zero} "
          f"({bus.frames[last_i][1].hex().upper()})")
    print(f"{'ok' if ok_counter else 'FAIL'}: counter {cmd_counter(last)} after "
          f"{cmd_counter(prev)}")
    print(f"{'ok' if driving else 'FAIL'}: the ValveCmd before it (cycle {c_prev}) was driving: {driving}")
    return 0 if ok_zero and ok_counter and driving else 1


def dm1_lists(bus):
    """Every DM1 on the bus as (index, cycle, [(SPN, FMI, occurrences), ...], most severe
    first): the single frame (zero or one DTC) and the BAM transfers (TpCm + TpDt, J1939-21)
    that carry two or more, reassembled here (J1939-73: lamps, then 4 bytes per DTC)."""
    out = []
    for i, c, d in bus.messages("DM1"):
        spn = d["Dtc1SpnLow"] + (d["Dtc1SpnHigh"] << 16)
        out.append((i, c, [(spn, d["Dtc1Fmi"], d["Dtc1OccurrenceCount"])] if spn else []))
    events = sorted([(i, c, "cm", d) for i, c, d in bus.messages("TpCm")]
                    + [(i, c, "dt", d) for i, c, d in bus.messages("TpDt")], key=lambda e: e[0])
    open_ = None
    for i, c, kind, d in events:
        if kind == "cm":
            open_ = {"i": i, "c": c, "pgn": d["TransferPgn"], "size": d["TotalSize"],
                     "packets": d["PacketCount"], "data": bytearray(), "seq": 0}
            continue
        if open_ is None or d["SequenceNumber"] != open_["seq"] + 1:
            open_ = None  # a tail without its announcement, or a lost packet
            continue
        open_["seq"] += 1
        open_["data"] += bytes(d[f"PacketByte{k}"] for k in range(1, 8))
        if open_["seq"] == open_["packets"]:
            if open_["pgn"] == 65226:
                data = bytes(open_["data"][:open_["size"]])
                dtcs = [(b[0] | (b[1] << 8) | ((b[2] >> 5) << 16), b[2] & 0x1F, b[3] & 0x7F)
                        for b in (data[k:k + 4] for k in range(2, len(data) - 3, 4))]
                out.append((open_["i"], open_["c"], dtcs))
            open_ = None
    return sorted(out, key=lambda e: e[0])


def cmd_fault(bus, args):
    """A fault reaction: from a start (the cycle of the last frame of --silent MESSAGE, or
    --from-cycle C) to the first all-zero ValveCmd, in SimSync cycles (at most --max-cycles);
    the valves were driven just before; the first DaemonStatus.ActiveFault after the start
    is --code, and the first DM1 after it carries SPN 520192 + code."""
    cmds = bus.messages("ValveCmd")
    if args.silent:
        frames = bus.messages(args.silent)
        if not frames:
            print(f"no {args.silent} frame in the log")
            return 1
        start_i, start_c, _ = frames[-1]
        what = f"the last {args.silent} frame"
    else:
        start_c = args.from_cycle
        start_i = next((i for i, c, _ in bus.messages("SimSync") if c == start_c), None)
        if start_i is None:
            print(f"no SimSync of cycle {start_c}")
            return 1
        what = "the start"
    failed = False
    before = [s for i, _, s in cmds if i < start_i]
    if not before or is_zero_cmd(before[-1]):
        print(f"FAIL: the valves were not driven when {what} was sent: nothing to check")
        failed = True
    zero = next(((i, c) for i, c, s in cmds if i > start_i and is_zero_cmd(s)), None)
    if zero is None:
        print(f"FAIL: no zero ValveCmd after {what} (cycle {start_c})")
        return 1
    delay = zero[1] - start_c
    ok = args.max_cycles is None or delay <= args.max_cycles
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: {what} in cycle {start_c}; first zero ValveCmd in cycle "
          f"{zero[1]}: {delay} cycles (limit {args.max_cycles})")
    # Zero from then on, unless asked otherwise.
    later = [c for i, c, s in cmds if i > zero[0] and not is_zero_cmd(s)]
    if later:
        print(f"FAIL: current again in cycle {later[0]} after the zero ValveCmd")
        failed = True
    status = next(((i, c, s) for i, c, s in bus.messages("DaemonStatus")
                   if i > start_i and s["ActiveFault"] != 0), None)
    if status is None:
        print("FAIL: no DaemonStatus with an ActiveFault after the start")
        return 1
    i, c, s = status
    ok = s["ActiveFault"] == args.code
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: first DaemonStatus.ActiveFault = {s['ActiveFault']} "
          f"(expected {args.code}) in cycle {c}, Mode {s['Mode']}")
    # The next DM1 with a DTC (a single frame, or a BAM when several faults are active):
    # its first, most severe DTC is the fault DaemonStatus names.
    dm1 = next(((c2, dtcs) for i2, c2, dtcs in dm1_lists(bus) if i2 > i and dtcs), None)
    if dm1 is None:
        print("FAIL: no DM1 after the fault")
        return 1
    c2, dtcs = dm1
    spn, fmi, occ = dtcs[0]
    ok = spn == SPN_BASE + args.code
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: next DM1 (cycle {c2}, {len(dtcs)} DTC): first SPN {spn} "
          f"(expected {SPN_BASE + args.code}), FMI {fmi}, occurrences {occ}; all: {dtcs}")
    return 1 if failed else 0


def cmd_link(bus, _args):
    """After a gap in the SimSync cycles (the link was down), zero current and Hold/Fault
    while enable stays held, until enable is released and pressed again; driving again
    after that re-engagement."""
    syncs = [c for _, c, _ in bus.messages("SimSync")]
    gaps = [(a, b) for a, b in zip(syncs, syncs[1:]) if b != a + 1]
    if not gaps:
        print("FAIL: no gap in the logged SimSync cycles: the link was never seen down")
        return 1
    down_c, up_c = gaps[0]
    print(f"link down after cycle {down_c}, first cycle logged again: {up_c} "
          f"({up_c - down_c - 1} cycles not seen on the bus)")
    joy = [(c, s["Button1"]) for _, c, s in bus.messages("Joystick") if c >= up_c]
    release = next((c for c, b in joy if b == 0), None)
    repress = next((c for c, b in joy if release is not None and c > release and b == 1), None)
    if release is None or repress is None:
        print("FAIL: no release and re-press of enable after the link came back")
        return 1
    failed = False
    held = [(c, s) for _, c, s in bus.messages("ValveCmd") if up_c <= c < repress]
    driving = [c for c, s in held if not is_zero_cmd(s)]
    ok = not driving
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: ValveCmd zero from cycle {up_c} to the re-press in cycle "
          f"{repress} (enable held until {release}): {len(held)} frames, "
          f"{len(driving)} driving (first: {driving[:1]})")
    status = [(c, s) for _, c, s in bus.messages("DaemonStatus") if up_c <= c < release]
    modes = sorted({s["Mode"] for _, s in status})
    faults = sorted({s["ActiveFault"] for _, s in status})
    ok = bool(status) and set(modes) <= {3, 4}
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: DaemonStatus modes while enable was held {modes} (3 Hold, 4 Fault), "
          f"active faults {faults}")
    before = [s for _, c, s in bus.messages("DaemonStatus") if c <= down_c]
    if before:
        print(f"last DaemonStatus before the link went down: Mode {before[-1]['Mode']}, "
              f"ActiveFault {before[-1]['ActiveFault']}")
    resumed = next((c for _, c, s in bus.messages("ValveCmd") if c >= repress and not is_zero_cmd(s)), None)
    ok = resumed is not None
    failed |= not ok
    print(f"{'ok' if ok else 'FAIL'}: driving again after the re-engagement: cycle {resumed}")
    return 1 if failed else 0


def cmd_count(bus, args):
    """How many MESSAGE frames have SIGNAL == VALUE (raw); at least --min."""
    n = sum(1 for _, _, s in bus.messages(args.message) if s[args.signal] == args.value)
    ok = n >= args.min
    print(f"{'ok' if ok else 'FAIL'}: {args.message} frames with {args.signal} = {args.value}: "
          f"{n} (at least {args.min})")
    return 0 if ok else 1


def percentile(sorted_values, q):
    """The nearest-rank q-quantile (0 < q <= 1) of an ascending list."""
    k = max(0, math.ceil(q * len(sorted_values)) - 1)
    return sorted_values[k]


def cmd_latency(bus, args):
    """SimSync k -> the first ValveCmd logged after it and before SimSync k+1 (the lock-step
    answer), from the candump receive stamps, over the cycles from the first answered one on
    (the daemon's address claim keeps it silent before; a command after the last SimSync,
    the daemon's safe-state frame at its stop, is not an answer). Prints and writes (--out) count,
    p50, p90, p99 and max in microseconds. The check is that at least --min-answered of the
    cycles were answered in order: a figure of time is a measurement here, not a pass mark.
    An answer logged before its SimSync (vcan delivers per CPU, see cycles) is counted as
    out of order and left out of the figures."""
    sync_id, cmd_id = bus.ids["SimSync"], bus.ids["ValveCmd"]
    latencies = []
    syncs = 0
    out_of_order = 0
    early = 0
    pending = None
    for (ident, data), t in zip(bus.frames, bus.times):
        if t is None:
            continue
        if ident == sync_id and len(data) == 8:
            if pending is not None and early:
                # The previous SimSync's answer came before it.
                early -= 1
                out_of_order += 1
            if latencies:
                syncs += 1
            pending = t
        elif ident == cmd_id:
            if pending is not None:
                if not latencies:
                    syncs = 1
                latencies.append(t - pending)
                pending = None
            elif latencies:
                early += 1
    answered = len(latencies)
    lines = [f"label {args.label}", f"cycles {syncs}", f"answered_in_order {answered}",
             f"out_of_order {out_of_order}"]
    if latencies:
        us = sorted(x * 1e6 for x in latencies)
        for name, q in (("p50", 0.5), ("p90", 0.9), ("p99", 0.99)):
            lines.append(f"{name}_us {percentile(us, q):.0f}")
        lines.append(f"max_us {us[-1]:.0f}")
    text = "".join(line + "\n" for line in lines)
    sys.stdout.write(text)
    if args.out:
        with open(args.out, "w", encoding="ascii") as f:
            f.write(text)
    share = (answered + out_of_order) / syncs if syncs else 0.0
    ok = syncs > 0 and share >= args.min_answered
    print(f"{'ok' if ok else 'FAIL'}: {args.label}: {answered + out_of_order} of {syncs} cycles answered "
          f"({share:.4f}, at least {args.min_answered})")
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dbc", required=True)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("first-zero-after-release", "link"):
        sub.add_parser(name).add_argument("log")
    p = sub.add_parser("valvecmds")
    p.add_argument("log")
    p.add_argument("--out")
    p.add_argument("--exclude")
    p = sub.add_parser("cycles")
    p.add_argument("log")
    p.add_argument("--trailing", type=int, default=0)
    # J1939-81: 250 ms after the daemon's Address Claimed, 10 ms per lock-step cycle.
    p.add_argument("--claim-cycles", type=int, default=25)
    p = sub.add_parser("tracking")
    p.add_argument("log")
    p.add_argument("trace")
    p.add_argument("config")
    p = sub.add_parser("events")
    p.add_argument("log")
    p.add_argument("message", nargs="+")
    p = sub.add_parser("fault")
    p.add_argument("log")
    p.add_argument("--code", type=int, required=True)
    p.add_argument("--silent")
    p.add_argument("--from-cycle", type=int)
    p.add_argument("--max-cycles", type=int)
    p = sub.add_parser("driver-timeout")
    p.add_argument("log")
    p.add_argument("--max-cycles", type=int, required=True)
    p = sub.add_parser("last-from")
    p.add_argument("log")
    p.add_argument("--source", required=True)
    p = sub.add_parser("count")
    p.add_argument("log")
    p.add_argument("message")
    p.add_argument("signal")
    p.add_argument("value", type=int)
    p.add_argument("--min", type=int, default=1)
    p = sub.add_parser("latency")
    p.add_argument("log")
    p.add_argument("--label", required=True)
    p.add_argument("--out")
    p.add_argument("--min-answered", type=float, default=0.99)
    # Several commands in one run ("CMD ARGS + CMD ARGS ..."): in the emulated VM starting
    # Python and importing cantools costs seconds, and each log is read once.
    argv = sys.argv[1:]
    if argv[:1] != ["--dbc"] or len(argv) < 3:
        ap.parse_args()
        ap.error("--dbc DBC must come first")
    dbc, rest = argv[1], argv[2:]
    parts = [[]]
    for a in rest:
        if a == "+":
            parts.append([])
        else:
            parts[-1].append(a)
    db = cantools.database.load_file(dbc)
    buses = {}
    failed = []
    for part in parts:
        args = ap.parse_args(["--dbc", dbc] + part)
        if args.log not in buses:
            buses[args.log] = Bus(db, args.log)
        rc = run(buses[args.log], args)
        if rc != 0:
            failed.append(" ".join(part))
    if len(parts) > 1:
        print(f"analyze: {len(parts) - len(failed)} of {len(parts)} checks passed"
              + (f"; failed: {'; '.join(failed)}" if failed else ""))
    sys.exit(1 if failed else 0)


def run(bus, args):
    handler = {
        "valvecmds": cmd_valvecmds,
        "cycles": cmd_cycles,
        "tracking": cmd_tracking,
        "events": cmd_events,
        "first-zero-after-release": cmd_first_zero_after_release,
        "fault": cmd_fault,
        "driver-timeout": cmd_driver_timeout,
        "last-from": cmd_last_from,
        "link": cmd_link,
        "count": cmd_count,
        "latency": cmd_latency,
    }[args.cmd]
    return handler(bus, args)


if __name__ == "__main__":
    main()
