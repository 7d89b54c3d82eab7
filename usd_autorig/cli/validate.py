"""``usdautorig validate FILE [--json] [--no-khronos]``: check a rig as its consumers will read it."""

from __future__ import annotations

import json
import sys

NAME = "validate"
HELP = ("check a USD (UsdValidation, Autorig schema, UsdSkel evaluation) or glTF rig "
        "(Khronos glTF-Validator, morph target structure); exit 0 only when clean")


def add_arguments(parser) -> None:
    parser.add_argument("file", help="a .usd/.usda/.usdc/.usdz or .glb/.gltf file")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--no-khronos", action="store_true",
        help="glTF: skip the Khronos glTF-Validator (needs Node.js), run only our own checks",
    )


def run(args) -> int:
    from usd_autorig.bake.validate import validate

    report = validate(args.file, khronos=not args.no_khronos)
    if args.json:
        out = {"file": report.path, "kind": report.kind, "ok": report.ok,
               "checks": list(report.checks), "problems": list(report.problems)}
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    elif report.ok:
        sys.stdout.write(f"{report.path}: ok ({', '.join(report.checks)})\n")
    else:
        sys.stdout.write(f"{report.path}: {len(report.problems)} problem(s)\n")
        for p in report.problems:
            sys.stdout.write(f"  - {p}\n")
    return 0 if report.ok else 1
