import sys

from famula_lib.experiments.command.cli import main

sys.exit(main())
