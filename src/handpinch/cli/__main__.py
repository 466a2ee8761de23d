"""``python -m handpinch.cli``: the same as the ``handpinch`` console script."""

import sys

from . import main

sys.exit(main())
