#!/usr/bin/env bash
# MuJoCo for `--features mujoco`, from the registries only: the PyPI wheel
# mujoco==3.17.0 carries libmujoco.so.3.17.0, the library mujoco-rs 7.0.0 is built
# against. Downloads the wheel with pip, checks its sha256 and the library's, unpacks
# the library into .mujoco/3.17.0/lib with the `libmujoco.so` link the crate's build
# script needs, and prints the variable to export. Idempotent: a checked library is
# kept.
#
#   eval "$(bash scripts/mujoco.sh)"     # sets MUJOCO_DYNAMIC_LINK_DIR
#   cargo build --release --features mujoco
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=3.17.0
WHEEL=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
WHEEL_SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
LIB_SHA256=23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad
LIB_DIR="$PWD/.mujoco/$VERSION/lib"
LIB="$LIB_DIR/libmujoco.so.$VERSION"

if [ "$(uname -sm)" != "Linux x86_64" ]; then
    echo "scripts/mujoco.sh: only Linux x86_64 is scripted; on $(uname -sm) install MuJoCo $VERSION and set MUJOCO_DYNAMIC_LINK_DIR to its lib/ folder" >&2
    exit 1
fi
if ! { [ -f "$LIB" ] && echo "$LIB_SHA256  $LIB" | sha256sum --check --status; }; then
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    # The cp311 wheel whatever the local Python: every cpXY wheel carries the same library.
    python3 -m pip download --quiet --no-deps --only-binary=:all: \
        --python-version 3.11 --platform manylinux_2_28_x86_64 \
        "mujoco==$VERSION" -d "$tmp" >&2
    if ! echo "$WHEEL_SHA256  $tmp/$WHEEL" | sha256sum --check --status; then
        echo "scripts/mujoco.sh: $WHEEL does not have the expected sha256 $WHEEL_SHA256; not using it" >&2
        exit 1
    fi
    mkdir -p "$LIB_DIR"
    python3 - "$tmp/$WHEEL" "$LIB.part" "mujoco/libmujoco.so.$VERSION" <<'PY'
import shutil, sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z, z.open(sys.argv[3]) as src, open(sys.argv[2], "wb") as dst:
    shutil.copyfileobj(src, dst)
PY
    if ! echo "$LIB_SHA256  $LIB.part" | sha256sum --check --status; then
        rm -f "$LIB.part"
        echo "scripts/mujoco.sh: the wheel's libmujoco.so.$VERSION does not have the expected sha256 $LIB_SHA256" >&2
        exit 1
    fi
    mv "$LIB.part" "$LIB"
fi
ln -sfn "libmujoco.so.$VERSION" "$LIB_DIR/libmujoco.so"
echo "export MUJOCO_DYNAMIC_LINK_DIR=$LIB_DIR"
