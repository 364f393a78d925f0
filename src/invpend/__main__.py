import sys

from invpend.cli import main

sys.exit(main())
