import sys

from hmamp.cli import main

sys.exit(main())
