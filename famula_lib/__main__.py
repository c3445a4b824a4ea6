import sys

from famula_lib.cli import main

sys.exit(main())
