import sys

from corticonf.cli import main

sys.exit(main())
