"""Draw the muscle template on the ICT-FaceKit neutral head into docs/muscle_template.png.

usage: python scripts/draw_muscle_template.py [--shared ../shared] [-o docs/muscle_template.png] [--makehuman OUT.png]

Red: linear muscles (dot = origin on the skull, ring = insertion on the skin); blue: sheet muscles
and their zone rectangles; green: sphincters (solid: ellipse of Eq. 6 / ``docs/muscles.md``, sphincters, dashed:
zone of influence); purple: outline of the fitted skull.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import usd_autorig  # noqa: F401
from usd_autorig.muscles import skull as S
from usd_autorig.muscles.overlay import draw_muscles
from usd_autorig.training import dataset as D
from usd_autorig.training.makehuman import makehuman_muscles
from usd_autorig.training.templates import ict_muscles, load_template, template_mediapipe


def _ict_neutral(shared: Path):
    model = np.load(shared / "data" / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    v = model["neutral"][:11248].astype(np.float64)
    tris = []
    for q in model["quads"][:11144]:
        tris.append(q[:3])
        if q[3] >= 0:
            tris.append(q[[0, 2, 3]])
    return v, np.asarray(tris, dtype=np.int64)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=None)
    ap.add_argument("-o", "--output", default="docs/muscle_template.png")
    ap.add_argument("--makehuman", default=None, help="also draw the MakeHuman template on its neutral head")
    a = ap.parse_args(argv)
    shared = D.shared_root(a.shared)
    v, f = _ict_neutral(shared)
    dense = template_mediapipe(v, load_template("ict"))
    skull = S.fit_skull_mesh(v, f, dense)
    img = draw_muscles(v, f, ict_muscles(v), skull, size=1200,
                       title="usd_autorig muscle template on the ICT-FaceKit neutral: red linear (dot origin on skull, ring "
                             "insertion), blue sheet zones, green sphincters (dashed: influence), purple skull outline")
    img.save(a.output)
    if a.makehuman:
        from usd_autorig.io.load import load

        head = load(shared / "data" / "heads" / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj")
        dense = template_mediapipe(head.vertices, load_template("makehuman"))
        skull = S.fit_skull(head, dense)
        draw_muscles(head.vertices, head.faces, makehuman_muscles(head.vertices), skull, size=1200,
                     title="usd_autorig muscle template carried onto the MakeHuman neutral").save(a.makehuman)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
