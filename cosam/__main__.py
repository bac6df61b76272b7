import sys

from cosam.cli import main

sys.exit(main())
