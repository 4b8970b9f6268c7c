import sys

from decpomdp.cli import main

sys.exit(main())
