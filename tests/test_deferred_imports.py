"""Stand-ins for modules a dependency imports but the rig never uses (usd_autorig.deferred_imports)."""

from __future__ import annotations

import subprocess
import sys

_CODE = """
import sys
from usd_autorig.deferred_imports import standing_in
before = set(sys.modules)
with standing_in("xmlrpc", "xmlrpc.client", "usd_autorig_no_such_module", "os"):
    import xmlrpc.client as client
    import os
    assert type(client).__name__ == "_ImportedOnUse", type(client)
    assert type(os).__name__ == "module"  # already imported: left alone
assert "xmlrpc" not in sys.modules and "xmlrpc.client" not in sys.modules
assert "usd_autorig_no_such_module" not in sys.modules
proxy = client.ServerProxy  # the first attribute imports the real module
import xmlrpc.client
assert proxy is xmlrpc.client.ServerProxy
assert type(sys.modules["xmlrpc.client"]).__name__ == "module"
print("ok")
"""


def test_stand_ins_load_the_real_module_on_first_use_and_leave_no_trace():
    out = subprocess.run([sys.executable, "-c", _CODE], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
