"""A stand-alone CAN hub on 127.0.0.1 (``python -m sitl.can_hub [--port P] [--channel can0]``):
the socketcand server of sitl/socketcand_hub.py with no simulator around it. It is a module of
its own because that one is compiled (config/compiled.py), and ``python -m`` runs sources only.
"""
from __future__ import annotations

import argparse
import sys

from sitl.socketcand_hub import DEFAULT_PORT, SocketcandHub


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="a CAN bus for processes on 127.0.0.1 "
                                             "(socketcand protocol, raw mode)")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT)
    ap.add_argument("--channel", default="can0", help="bus name clients open")
    args = ap.parse_args(argv)
    hub = SocketcandHub("127.0.0.1", args.port, args.channel)
    print(f"CAN_HUB_PORT {hub.port}", flush=True)
    try:
        hub.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        hub.close()
        print(f"[can-hub] {hub.frames_in} frames from clients, {hub.malformed} malformed, "
              f"{hub.dropped} dropped for clients not reading", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
