"""Suite-wide settings: the roadmap repair is off (``C2G_ROADMAP_REPAIR=0``) except where a test turns it on.

Every gen3 scene would otherwise invalidate the shipped roadmap on a background thread and every server would
compile its kernels at start-up, which costs the 2-core CI machine minutes; the repair's own tests
(tests/service/planner/test_roadmap_repair.py and the gen3 planner test) turn it on.
"""

import os

os.environ.setdefault("C2G_ROADMAP_REPAIR", "0")
