"""Run inside the usd-core venv that still ships it (.tools/usdcheck-venv): the ARKit compliance checker.

usage: python arkit_probe.py FILE.usdz  -> JSON on stdout: {"failed": [...], "errors": [...], "warnings": [...]}
"""

import json
import sys

from pxr import UsdUtils

checker = UsdUtils.ComplianceChecker(arkit=True, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                                     skipVariants=False, verbose=False)
checker.CheckCompliance(sys.argv[1])
json.dump({"failed": list(checker.GetFailedChecks()), "errors": list(checker.GetErrors()),
           "warnings": list(checker.GetWarnings()), "usd": ".".join(map(str, __import__("pxr").Usd.GetVersion()))},
          sys.stdout)
