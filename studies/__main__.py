"""``python -m studies``: the studies, one at a time, outside Snakemake.

    python -m studies list                        # the declared studies and their outputs
    python -m studies run step_load [--configfile my.yaml] [--results DIR]

``run NAME`` is ``python -m studies.NAME`` (:func:`studies.cli.main`); the whole pipeline,
report and check: ``snakemake --cores 2``; validating config files: ``python -m studies.settings``.
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m studies", description="Run or list the declared studies outside "
                                 "Snakemake (the whole pipeline: snakemake --cores 2).")
    sub = ap.add_subparsers(dest="command", required=True, metavar="{list,run}")
    sub.add_parser("list", help="the declared studies, in order, with their outputs")
    run = sub.add_parser("run", help="run one study: python -m studies run NAME --help", add_help=False)
    run.add_argument("name", metavar="NAME")
    args, rest = ap.parse_known_args(argv)
    from studies import registry

    if args.command == "list":
        if rest:
            ap.error(f"unrecognized arguments: {' '.join(rest)}")
        for s in registry.studies():
            print(f"{s.name:24s} {', '.join(o.path for o in s.outputs.values())}")
        return 0
    names = [s.name for s in registry.studies()]
    if args.name not in names:
        ap.error(f"no study named {args.name!r}; declared: {', '.join(names)}")
    from studies import cli

    return cli.main(args.name, rest)


if __name__ == "__main__":
    sys.exit(main())
