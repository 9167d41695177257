"""``python -m studies.claims [--configfile F ...] [--results DIR]``: the claims study alone."""
from studies import cli, registry

if __name__ == "__main__":
    raise SystemExit(cli.main(registry.get("claims")))
