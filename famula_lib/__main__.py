import sys

from famula_lib.experiments.cli import main

sys.exit(main())
