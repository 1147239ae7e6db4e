import sys

from objcomp_replay.cli import main

sys.exit(main())
