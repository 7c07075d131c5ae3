"""``python -m cyclo_cosim.cli``: the cyclo-cosim command."""
import sys

from . import main

sys.exit(main())
