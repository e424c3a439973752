import sys

from compose.cli.main import main

sys.exit(main())
