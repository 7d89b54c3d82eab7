"""``python -m usd_autorig`` runs the ``usdautorig`` command."""

import sys

from usd_autorig.cli import main

sys.exit(main())
