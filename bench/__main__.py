"""``python -m bench [suite ...]``: run benchmarks, print JSON, write bench/results.json."""

import json
import sys
from pathlib import Path

from robots.files import save_text_atomic

from . import SUITES, run_all

suites = [a for a in sys.argv[1:] if not a.startswith("-")] or list(SUITES)
result = run_all(suites, quick="--quick" in sys.argv)
text = json.dumps(result, indent=2, sort_keys=True)
print(text)
save_text_atomic(Path(__file__).with_name("results.json"), text + "\n")
