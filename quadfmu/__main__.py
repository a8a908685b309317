"""``python -m quadfmu`` is the ``quadfmu`` command."""

import sys

from .cli import main

sys.exit(main())
