"""``python -m gcs`` is ``drca-gcs``."""

import sys

from gcs.cli import main

sys.exit(main())
