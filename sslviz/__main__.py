import sys

from sslviz.cli import main

sys.exit(main())
