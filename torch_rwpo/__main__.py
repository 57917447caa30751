"""``python -m torch_rwpo`` runs the command line."""

import sys

from torch_rwpo.cli import main

sys.exit(main())
