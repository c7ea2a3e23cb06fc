import sys

from sslrl.experiments.cli import main

sys.exit(main())
