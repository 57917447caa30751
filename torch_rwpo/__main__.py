"""``python -m torch_rwpo`` runs the command line."""

import sys

from torch_rwpo.app.cli import main

sys.exit(main())
