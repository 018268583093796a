"""Makes the test helpers beside this file importable (``from reference import ...``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from hypothesis import settings

# Fixed examples: every run of the suite draws the same hypothesis cases (reproducible in CI);
# widen the search locally with `--hypothesis-profile=explore`.
settings.register_profile("iaac", derandomize=True, print_blob=True)
settings.register_profile("explore", max_examples=1000)
settings.load_profile("iaac")
