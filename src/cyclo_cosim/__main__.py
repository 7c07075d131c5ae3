"""``python -m cyclo_cosim``: the cyclo-cosim command."""
import sys

from .cli import main

sys.exit(main())
