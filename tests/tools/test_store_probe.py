"""tools/store_probe.py refuses a negative --settle-s before it starts anything."""

import subprocess
import sys
from pathlib import Path

PROBE = Path(__file__).resolve().parents[2] / "tools" / "store_probe.py"


def test_a_negative_settle_time_is_refused_naming_the_flag():
    done = subprocess.run([sys.executable, str(PROBE), "--urls", "http://127.0.0.1:9,http://127.0.0.1:9",
                           "--redis-port", "9", "--settle-s", "-1"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--settle-s must be >= 0; got -1.0" in done.stderr
