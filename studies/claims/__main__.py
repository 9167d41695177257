"""``python -m studies.claims [--configfile F ...] [--results DIR]``: the claims study alone."""
from studies import registry

if __name__ == "__main__":
    raise SystemExit(registry.cli(registry.get("claims")))
