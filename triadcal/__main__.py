import sys

from triadcal.cli import main

sys.exit(main())
