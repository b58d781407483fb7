"""``python -m service``: the job service (the same as ``grfsim serve``)."""
import sys

from .cli import main

sys.exit(main())
