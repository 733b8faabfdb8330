"""``python -m nsppc``: the same as the ``nsppc`` command."""

import sys

from .cli import main

sys.exit(main())
