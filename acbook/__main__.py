"""`python -m acbook ...` is the `acbook` command."""

import sys

from acbook.cli import main

sys.exit(main())
