"""``python -m emato_sumo``: the command line, :func:`emato_sumo.cli.main.main`."""

import sys

from emato_sumo.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
