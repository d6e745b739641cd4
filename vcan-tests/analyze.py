#!/usr/bin/env python3
"""Analysis of the daemon and plant scenarios: candump -L logs decoded with the project's DBC.

Every frame of the lock-step exchange is placed in its cycle by the SimSync frame that opens
the cycle (CycleIndex, SimTime): the plant sends its sensor frames, then SimSync; the daemon
answers with ValveCmd and its status frames before the plant's next cycle. Frames before the
first SimSync belong to cycle -1.

Subcommands (each prints its figures; exit status 1 = the check failed, with the reason):

  valvecmds LOG                 the ValveCmd payloads in order, one hex string a line
  cycles LOG [--trailing K]     every SimSync cycle has exactly one ValveCmd; K more at the end
  tracking LOG TRACE CONFIG     tracking over the Feed phase, on the plant's true state
  events LOG MESSAGE...         decoded MESSAGE frames with their cycle, one a line
  zero-after LOG MESSAGE        cycles from the last MESSAGE frame to the first zero ValveCmd
  first-zero-after-release LOG  the first ValveCmd after the first joystick release is zero
"""

import argparse
import math
import sys
import tomllib

import cantools

# The bounds for the nominal stroke (grip point off the line, orientation error),
# judged over the Feed phase on the plant's true state.
LATERAL_MAX_M = 0.020
LATERAL_RMS_M = 0.005
ORIENTATION_MAX_DEG = 0.15
ORIENTATION_RMS_DEG = 0.05

# DaemonStatus.Mode values (DBC value table).
MODE_FEED = 2


def read_log(path):
    """(can id, data bytes) of every frame of a candump -L log, in order."""
    frames = []
    with open(path, encoding="ascii") as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            ident, data = parts[2].split("#", 1)
            frames.append((int(ident, 16), bytes.fromhex(data)))
    return frames


class Bus:
    """A log's frames with their cycle, decoding only the messages asked for."""

    def __init__(self, db, path):
        self.db = db
        self.ids = {m.name: m.frame_id for m in db.messages}
        self.frames = read_log(path)
        sync_id = self.ids["SimSync"]
        self.cycle_of = []
        cycle = -1
        for ident, data in self.frames:
            if ident == sync_id and len(data) == 8:
                cycle = int.from_bytes(data[0:4], "little")
            self.cycle_of.append(cycle)

    def messages(self, name):
        """(index, cycle, decoded signals) of every frame of message NAME that decodes."""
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


def is_zero_cmd(sig):
    """A ValveCmd with all currents 0 and all channels disabled."""
    return all(sig[f"{c}Current"] == 0 for c in ("Boom", "Arm", "Tilt")) and all(
        sig[f"{c}Enable"] == 0 for c in ("Boom", "Arm", "Tilt")
    )


def cmd_valvecmds(bus, _args):
    for p in bus.payloads("ValveCmd"):
        print(p)
    return 0


def cmd_cycles(bus, args):
    """Every SimSync cycle answered by exactly one ValveCmd; the last --trailing ValveCmd
    frames (the safe-state frame sent when the daemon stops) are checked apart: zero, and
    each with the counter advanced by one."""
    syncs = [c for _, c, _ in bus.messages("SimSync")]
    cmds = bus.messages("ValveCmd")
    trailing = cmds[len(cmds) - args.trailing:] if args.trailing else []
    cmds = cmds[: len(cmds) - args.trailing]
    per_cycle = {}
    for _, c, _ in cmds:
        per_cycle[c] = per_cycle.get(c, 0) + 1
    bad = [(c, per_cycle.get(c, 0)) for c in syncs if per_cycle.get(c, 0) != 1]
    outside = sum(n for c, n in per_cycle.items() if c not in set(syncs))
    print(f"SimSync cycles: {len(syncs)}, ValveCmd frames answering them: {len(cmds)}")
    print(f"cycles without exactly one ValveCmd: {len(bad)}")
    for c, n in bad[:10]:
        print(f"  cycle {c}: {n} ValveCmd frames")
    print(f"ValveCmd frames outside a SimSync cycle: {outside}")
    failed = bool(bad) or outside > 0
    counter = cmds[-1][2]["MessageCounter"] if cmds else None
    for _, _, s in trailing:
        ok = is_zero_cmd(s) and counter is not None and s["MessageCounter"] == (counter + 1) % 16
        print(f"{'ok' if ok else 'FAIL'}: trailing ValveCmd zero={is_zero_cmd(s)} counter "
              f"{s['MessageCounter']} after {counter}")
        failed |= not ok
        counter = s["MessageCounter"]
    return 1 if failed else 0


def cmd_tracking(bus, args):
    with open(args.config, "rb") as f:
        theta_d = math.radians(tomllib.load(f)["operator"]["line_angle_deg"])
    feed_cycles = {c for _, c, s in bus.messages("DaemonStatus") if s["Mode"] == MODE_FEED}
    if not feed_cycles:
        print("the daemon never reported Feed")
        return 1
    # The line: through the grip point at the first Feed cycle, along E_d (pile tip
    # direction); lateral = the component across it, along D_d.
    e_d = (math.sin(theta_d), -math.cos(theta_d))
    d_d = (math.cos(theta_d), math.sin(theta_d))
    g0 = None
    lat, ori, fed = [], [], 0.0
    with open(args.trace, encoding="ascii") as f:
        header = f.readline().strip().split(",")
        col = {name: i for i, name in enumerate(header)}
        for line in f:
            v = line.strip().split(",")
            # The row of time t is the state the daemon saw in the cycle of SimTime t.
            cycle = round(float(v[col["time_s"]]) * 100)
            if cycle not in feed_cycles:
                continue
            g = (float(v[col["grip_x_m"]]), float(v[col["grip_y_m"]]))
            if g0 is None:
                g0 = g
            dx = (g[0] - g0[0], g[1] - g0[1])
            lat.append(dx[0] * d_d[0] + dx[1] * d_d[1])
            fed = max(fed, dx[0] * e_d[0] + dx[1] * e_d[1])
            e = float(v[col["theta_rad"]]) - theta_d
            ori.append(math.degrees(math.atan2(math.sin(e), math.cos(e))))
    if not lat:
        print("no trace row in a Feed cycle")
        return 1
    rms = lambda xs: math.sqrt(sum(x * x for x in xs) / len(xs))  # noqa: E731
    figures = [
        ("grip point off the line, max (mm)", max(abs(x) for x in lat) * 1e3, LATERAL_MAX_M * 1e3),
        ("grip point off the line, RMS (mm)", rms(lat) * 1e3, LATERAL_RMS_M * 1e3),
        ("orientation error, max (deg)", max(abs(x) for x in ori), ORIENTATION_MAX_DEG),
        ("orientation error, RMS (deg)", rms(ori), ORIENTATION_RMS_DEG),
    ]
    print(f"Feed phase: {len(lat)} cycles, fed {fed:.3f} m along the line")
    failed = 0
    for what, value, bound in figures:
        ok = value <= bound
        failed += not ok
        print(f"{'ok' if ok else 'FAIL'}: {what} = {value:.4f} (bound {bound})")
    return 1 if failed else 0


def cmd_events(bus, args):
    rows = []
    for name in args.message:
        rows += [(i, c, name, s) for i, c, s in bus.messages(name)]
    for _, c, name, s in sorted(rows, key=lambda r: r[0]):
        print(f"{c} {name} " + " ".join(f"{k}={v}" for k, v in s.items()))
    return 0


def cmd_zero_after(bus, args):
    """Cycles from the cycle of the last MESSAGE frame to the first all-zero ValveCmd after it."""
    frames = bus.messages(args.message)
    if not frames:
        print(f"no {args.message} frame in the log")
        return 1
    last_i, last_c, _ = frames[-1]
    for i, c, s in bus.messages("ValveCmd"):
        if i > last_i and is_zero_cmd(s):
            print(f"last {args.message} in cycle {last_c}; first zero ValveCmd in cycle {c}; "
                  f"cycles: {c - last_c}")
            return 0
    print(f"no zero ValveCmd after the last {args.message} (cycle {last_c})")
    return 1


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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dbc", required=True)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("valvecmds", "first-zero-after-release"):
        sub.add_parser(name).add_argument("log")
    p = sub.add_parser("cycles")
    p.add_argument("log")
    p.add_argument("--trailing", type=int, default=0)
    p = sub.add_parser("tracking")
    p.add_argument("log")
    p.add_argument("trace")
    p.add_argument("config")
    p = sub.add_parser("events")
    p.add_argument("log")
    p.add_argument("message", nargs="+")
    p = sub.add_parser("zero-after")
    p.add_argument("log")
    p.add_argument("message")
    args = ap.parse_args()
    bus = Bus(cantools.database.load_file(args.dbc), args.log)
    handler = {
        "valvecmds": cmd_valvecmds,
        "cycles": cmd_cycles,
        "tracking": cmd_tracking,
        "events": cmd_events,
        "zero-after": cmd_zero_after,
        "first-zero-after-release": cmd_first_zero_after_release,
    }[args.cmd]
    sys.exit(handler(bus, args))


if __name__ == "__main__":
    main()
