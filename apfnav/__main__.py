import sys

from apfnav.cli import main

sys.exit(main())
