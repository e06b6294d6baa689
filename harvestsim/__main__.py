"""``python -m harvestsim`` runs the command line."""

import sys

from harvestsim.cli import main

sys.exit(main())
