"""``python -m optivelo``: the command line of :mod:`optivelo.cli`."""

from optivelo.cli import run

if __name__ == "__main__":
    run()
