"""``python -m nsppc``: the same as the ``nsppc`` command."""

import sys

from nsppc.cli import main

sys.exit(main())
