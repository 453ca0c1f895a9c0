import sys

from gaitlab.app.cli.main import main

sys.exit(main())
