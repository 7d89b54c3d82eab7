"""``usdautorig view RIG.glb -o VIEW.html [--serve] [--port N]``."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

NAME = "view"
HELP = "write a self-contained HTML viewer of a rig's glb (sliders, clips, overlays), or serve it on 127.0.0.1"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("input", help="the rig's .glb (from `usdautorig rig --gltf` or `usdautorig animate --gltf`)")
    parser.add_argument("-o", "--output", help="the page: .html (needed unless --serve)")
    parser.add_argument("--serve", action="store_true", help="serve the page on 127.0.0.1 (a free port) until Ctrl-C")
    parser.add_argument("--port", type=int, default=0, help="with --serve: this port instead of a free one")


def run(args) -> int:
    from usd_autorig.errors import EXIT_BAD_INPUT, OutputError
    from usd_autorig.io.atomic import check_writable, write_text
    from usd_autorig.view.page import build_page, read_glb

    if args.output is None and not args.serve:
        log.error("error: give -o VIEW.html, --serve, or both")
        return EXIT_BAD_INPUT
    if args.output is not None:
        if Path(args.output).suffix.lower() != ".html":
            raise OutputError("must end in .html", args.output)
        if Path(args.output).absolute() == Path(args.input).absolute():
            raise OutputError("would replace the input", args.output)
        check_writable(args.output)
    page = build_page(read_glb(args.input), title=Path(args.input).stem)
    if args.output is not None:
        write_text(args.output, page)
        sys.stdout.write(f"{Path(args.output).absolute()}\n")
    if args.serve:
        from usd_autorig.view.serve import page_server

        server = page_server(page, args.port)
        sys.stdout.write(f"http://127.0.0.1:{server.server_address[1]}/\n")
        sys.stdout.flush()
        try:
            server.serve_forever()
        finally:
            server.server_close()
    return 0
