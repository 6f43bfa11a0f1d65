"""``python -m pegasus.gym worker|describe|seeds``: the commands pegasus runs."""

import argparse
import json
import sys


def _worker(args):
    from .worker import serve

    return serve(args)


def _describe(args):
    from .environment import InterfaceError, describe

    config = None
    if args.env_config_json is not None:
        config = json.loads(args.env_config_json)
        if not isinstance(config, dict):
            print("--env-config must be a JSON object of gymnasium.make's keyword arguments",
                  file=sys.stderr)
            return 2
    try:
        print(describe(args.env, config))
    except InterfaceError as e:
        print(f"{args.env}: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - gymnasium's errors, as one line
        print(f"{type(e).__name__}: {e}".splitlines()[0], file=sys.stderr)
        return 2
    return 0


def _seeds(args):
    from .scenarios import reset_seed

    heldout = args.split == "heldout"
    print(json.dumps([reset_seed(args.seed, heldout, i) for i in range(args.count)]))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m pegasus.gym")
    commands = parser.add_subparsers(dest="command", required=True)

    worker = commands.add_parser("worker", help="a farm worker (started by pegasus)")
    worker.add_argument("--prefix", required=True)
    worker.add_argument("--root", required=True)
    worker.add_argument("--run-id", type=int, required=True)
    worker.add_argument("--slot", type=int, required=True)
    worker.add_argument("--parent-pid", type=int, required=True)
    worker.set_defaults(run=_worker)

    describe = commands.add_parser("describe", help="an environment's interface, as JSON")
    describe.add_argument("--env", required=True, help="a gymnasium id, e.g. CartPole-v1")
    describe.add_argument("--env-config-json", help="gymnasium.make's keyword arguments")
    describe.set_defaults(run=_describe)

    seeds = commands.add_parser("seeds", help="the reset seeds of a scenario set")
    seeds.add_argument("--seed", type=int, required=True)
    seeds.add_argument("--split", choices=["training", "heldout"], default="training")
    seeds.add_argument("--count", type=int, required=True)
    seeds.set_defaults(run=_seeds)

    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
