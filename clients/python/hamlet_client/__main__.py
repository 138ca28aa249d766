"""``python -m hamlet_client`` runs the evaluation CLI (same as ``python -m hamlet_client.eval``)."""

import sys

from .eval import main

sys.exit(main())
