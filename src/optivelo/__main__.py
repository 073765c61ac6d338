"""``python -m optivelo``: the command line of :mod:`optivelo.cli`."""

from optivelo.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
