import sys

from sslrl.cli import main

sys.exit(main())
