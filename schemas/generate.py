"""Regenerate the Autorig schema's generated files from ``schemas/schema.usda``.

Runs usd-core's own ``usdGenSchema.py`` (it needs jinja2), fills the codeless
plugin's placeholders, and copies the two generated files into the package
(``usd_autorig/_schema``), which is what USD loads at run time::

    python schemas/generate.py            # rewrite schemas/ and usd_autorig/_schema/
    python schemas/generate.py --check    # exit 1 if anything committed differs
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PACKAGE_DIR = HERE.parent / "usd_autorig" / "_schema"
GENERATED = ("generatedSchema.usda", "plugInfo.json")


def _usd_gen_schema() -> Path:
    import pxr.Usd

    script = Path(pxr.Usd.__file__).parent / "usdGenSchema.py"
    if not script.is_file():
        raise SystemExit(f"{script}: usdGenSchema.py is not in this usd-core")
    return script


def generate(out_dir: Path) -> None:
    """Write ``generatedSchema.usda`` and ``plugInfo.json`` into ``out_dir``."""
    subprocess.run(
        [sys.executable, str(_usd_gen_schema()), str(HERE / "schema.usda"), str(out_dir)],
        check=True,
        capture_output=True,
        text=True,
    )
    info_path = out_dir / "plugInfo.json"
    text = info_path.read_text()
    # usdGenSchema leaves a comment header and @PLUG_INFO_*@ placeholders for codeless schemas
    header, _, body = text.partition("{")
    info = json.loads("{" + body)
    for plugin in info["Plugins"]:
        plugin["LibraryPath"] = ""
        plugin["ResourcePath"] = "."
        plugin["Root"] = "."
        plugin["Type"] = "resource"
    info_path.write_text(header + json.dumps(info, indent=4, sort_keys=True) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        generate(tmp)
        if args.check:
            stale = [
                str(folder / name)
                for folder in (HERE, PACKAGE_DIR)
                for name in GENERATED
                if not (folder / name).is_file() or (folder / name).read_bytes() != (tmp / name).read_bytes()
            ]
            for path in stale:
                print(f"stale: {path}", file=sys.stderr)
            return 1 if stale else 0
        PACKAGE_DIR.mkdir(parents=True, exist_ok=True)
        for name in GENERATED:
            shutil.copyfile(tmp / name, HERE / name)
            shutil.copyfile(tmp / name, PACKAGE_DIR / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
