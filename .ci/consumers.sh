#!/usr/bin/env bash
# Install the external consumers the test suite drives, all under $REPO/.tools/
# (gitignored). Idempotent: a second run only checks what is there.
#   - tinygltf (Debian libtinygltf-dev + nlohmann-json3-dev) -> system headers and library
#   - Khronos glTF-Validator (npm)            -> .tools/node/node_modules/gltf-validator
#   - three.js (npm) in headless Chromium (Debian chromium) -> .tools/node/node_modules/three
#   - chromedriver (Debian chromium-driver)  -> the viewer page's tests (Selenium) and the batch summary page (tests/batch)
#   - Blender as a Python module (PyPI bpy)   -> .tools/bpy-venv (needs numpy<2, so its own venv)
#   - usd-core with the ARKit compliance checker (UsdUtils.ComplianceChecker, gone from the
#     usd-core the package uses)              -> .tools/usdcheck-venv (test-only)
#   - strace (Debian)                         -> traces reads and sockets in tests/hostile
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TOOLS="$REPO/.tools"
mkdir -p "$TOOLS"

# --- tinygltf ---------------------------------------------------------------
# (tiny_gltf.h includes nlohmann/json.hpp; the implementation is in libtinygltf)
if [ ! -f /usr/include/tiny_gltf.h ] || [ ! -f /usr/include/nlohmann/json.hpp ]; then
    if command -v apt-get >/dev/null; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get install -y libtinygltf-dev nlohmann-json3-dev || \
            { apt-get update && apt-get install -y libtinygltf-dev nlohmann-json3-dev; }
    else
        echo "consumers.sh: no apt-get; install tinygltf headers yourself" >&2
    fi
fi
command -v g++ >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y g++ || { apt-get update && apt-get install -y g++; }; }

# --- strace (tests/hostile trace what a run opens and connects) -------------
command -v strace >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y strace || { apt-get update && apt-get install -y strace; }; }

# --- glTF-Validator -----------------------------------------------------------
VALIDATOR_VERSION="2.0.0-dev.3.10"
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y nodejs npm || { apt-get update && apt-get install -y nodejs npm; }
fi
if [ ! -f "$TOOLS/node/node_modules/gltf-validator/package.json" ] || \
   ! grep -q "\"version\": \"$VALIDATOR_VERSION\"" "$TOOLS/node/node_modules/gltf-validator/package.json"; then
    mkdir -p "$TOOLS/node"
    [ -f "$TOOLS/node/package.json" ] || echo '{"name": "usd-autorig-tools", "private": true}' > "$TOOLS/node/package.json"
    npm install --prefix "$TOOLS/node" --no-audit --no-fund "gltf-validator@$VALIDATOR_VERSION"
fi

# --- three.js + Chromium ----------------------------------------------------------
THREE_VERSION="0.170.0"
# chromium-driver: the viewer page's tests drive Chromium with Selenium (tests/view)
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y chromium chromium-driver || { apt-get update && apt-get install -y chromium chromium-driver; }
fi
if [ ! -f "$TOOLS/node/node_modules/three/package.json" ] || \
   ! grep -q "\"version\": \"$THREE_VERSION\"" "$TOOLS/node/node_modules/three/package.json"; then
    npm install --prefix "$TOOLS/node" --no-audit --no-fund "three@$THREE_VERSION"
fi

# --- Blender (bpy) ------------------------------------------------------------
BPY_VERSION="5.0.1"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null || PY=python3
if [ ! -x "$TOOLS/bpy-venv/bin/python" ] || \
   ! "$TOOLS/bpy-venv/bin/python" -c "import bpy, sys; sys.exit(0 if bpy.app.version_string.startswith('${BPY_VERSION%.*}') else 1)" >/dev/null 2>&1; then
    rm -rf "$TOOLS/bpy-venv"
    "$PY" -m venv "$TOOLS/bpy-venv"
    "$TOOLS/bpy-venv/bin/pip" install --quiet --upgrade pip
    "$TOOLS/bpy-venv/bin/pip" install --quiet "bpy==$BPY_VERSION" "numpy<2"
fi
# --- usd-core with UsdUtils.ComplianceChecker (ARKit rules) ---------------------
CHECKER_USD_VERSION="25.8"
if [ ! -x "$TOOLS/usdcheck-venv/bin/python" ] || \
   ! "$TOOLS/usdcheck-venv/bin/python" -c "from pxr import Usd, UsdUtils; UsdUtils.ComplianceChecker; import sys; sys.exit(0 if Usd.GetVersion() == (0, ${CHECKER_USD_VERSION%.*}, ${CHECKER_USD_VERSION#*.}) else 1)" >/dev/null 2>&1; then
    rm -rf "$TOOLS/usdcheck-venv"
    "$PY" -m venv "$TOOLS/usdcheck-venv"
    "$TOOLS/usdcheck-venv/bin/pip" install --quiet --upgrade pip
    "$TOOLS/usdcheck-venv/bin/pip" install --quiet "usd-core==$CHECKER_USD_VERSION" "numpy<2"
fi
# that wheel ships without the shader definitions (UsdPreviewSurface, UsdUVTexture, ...): without them the
# checker calls every shader invalid. The project's own usd-core has the same (data) files: copy them in.
CHECKER_PLUG="$("$TOOLS/usdcheck-venv/bin/python" -c 'import os, pxr; print(os.path.join(os.path.dirname(pxr.__file__), "pluginfo"))')"
if [ ! -f "$CHECKER_PLUG/usdShaders/resources/shaders/shaderDefs.usda" ]; then
    MAIN_PY="${MAIN_PYTHON:-$REPO/.venv/bin/python}"
    MAIN_PLUG="$("$MAIN_PY" -c 'import os, pxr; print(os.path.join(os.path.dirname(pxr.__file__), "pluginfo"))')"
    cp -r "$MAIN_PLUG/usdShaders" "$CHECKER_PLUG/"
    mkdir -p "$CHECKER_PLUG/usdHydra/resources"
    cp -r "$MAIN_PLUG/usdHydra/resources/shaders" "$CHECKER_PLUG/usdHydra/resources/"
fi
echo "consumers.sh: tinygltf, gltf-validator $VALIDATOR_VERSION, three $THREE_VERSION + chromium, bpy $BPY_VERSION, usd-core $CHECKER_USD_VERSION (ARKit checker) ready under $TOOLS"
