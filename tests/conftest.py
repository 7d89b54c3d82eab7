"""Shared pytest fixtures.

``shared_data`` points at ``../shared/data`` (the real heads, never committed).
When that folder is absent the tests that need it skip with a reason, except
under ``CI=true``, where a missing folder is a failure.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# ../shared/data from the project root; a git worktree one level deeper (e.g. wt/<branch>) looks one more up
SHARED_DATA = next(
    (p / "shared" / "data" for p in (ROOT.parent, ROOT.parent.parent) if (p / "shared" / "data").is_dir()),
    ROOT.parent / "shared" / "data",
)


def _shared_or_skip() -> Path:
    if SHARED_DATA.is_dir():
        return SHARED_DATA
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{SHARED_DATA} is missing, and CI=true requires the shared heads")
    pytest.skip(f"{SHARED_DATA} is absent (a clone outside the workplace): shared heads not available")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of shared heads (``../shared/data``)."""
    return _shared_or_skip()


@pytest.fixture(scope="session")
def heads(shared_data) -> dict[str, Path]:
    """One representative file per shared head source."""
    h = shared_data / "heads"
    return {
        "lee_perry_smith": h / "lee_perry_smith" / "LeePerrySmith_textured.glb",
        "ict_facekit": h / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj",
        "makehuman": h / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj",
        "meshmonk_template": h / "meshmonk_template" / "template.ply",
    }


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


#: the shapes of the bundled sample's rig that tests/view and tests/performance share
SAMPLE_SHAPES = ("jawOpen,eyeBlinkLeft,eyeBlinkRight,mouthSmileLeft,mouthSmileRight,browInnerUp,browDownLeft,"
                 "browDownRight,mouthPucker,mouthFunnel,emotions")


@pytest.fixture(scope="session")
def sample_rig(tmp_path_factory) -> dict[str, Path]:
    """The bundled sample rigged once per session: ``usd``, ``glb`` and ``html`` (the viewer page)."""
    from usd_autorig.pipeline import rig

    folder = tmp_path_factory.mktemp("sample_rig")
    files = {"usd": folder / "face.usdc", "glb": folder / "face.glb", "html": folder / "face.html"}
    rig(ROOT / "samples" / "meshmonk_face" / "face.ply", files["usd"], gltf=files["glb"], view=files["html"],
        shapes=SAMPLE_SHAPES)
    return files
