import sys

from fomav.cli import main

sys.exit(main())
