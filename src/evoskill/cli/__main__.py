import sys

from evoskill.cli import main

sys.exit(main())
