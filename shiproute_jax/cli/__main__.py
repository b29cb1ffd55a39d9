"""``python -m shiproute_jax.cli``: the ``shiproute`` program."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
