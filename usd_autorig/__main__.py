"""``python -m usd_autorig`` runs the ``usdautorig`` command."""

import sys

from .cli import main

sys.exit(main())
