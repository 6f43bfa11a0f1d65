"""``python -m pegasus.farm_worker``: a farm worker of an ``Objective`` whose backend is
``farm``, run by this interpreter and the compiled extension (the same code as
``pegasus worker``)."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m pegasus.farm_worker")
    parser.add_argument("--prefix", required=True)
    parser.add_argument("--root", required=True)
    parser.add_argument("--run-id", type=int, required=True)
    parser.add_argument("--slot", type=int, required=True)
    parser.add_argument("--parent-pid", type=int, required=True)
    args = parser.parse_args(argv)
    from ._native import serve_worker

    return serve_worker(args.prefix, args.root, args.run_id, args.slot, args.parent_pid)


if __name__ == "__main__":
    sys.exit(main())
