#!/usr/bin/env bash
# Fetches the Meta-World 3.1.1 Sawyer hammer scene into assets/metaworld/.
# Idempotent: silent and instant when the scene is already there.
# Usage: assets/fetch.sh   (from anywhere; the Makefile's `assets` target)
# Env: HAMMERLAB_WHEEL=/path/to/metaworld-3.1.1-py3-none-any.whl skips the download.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
dest="$here/metaworld"
scene="sawyer_xyz/sawyer_hammer.xml"
[ -f "$dest/$scene" ] && exit 0

die() { echo "hammerlab assets: $*" >&2; exit 1; }
command -v python3 >/dev/null 2>&1 || die "python3 not found: run 'make deps' (apt-get install python3 python3-pip)"

pin="$(awk '{print $1}' "$here/metaworld-3.1.1.sha256")"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

wheel="${HAMMERLAB_WHEEL:-}"
if [ -z "$wheel" ]; then
  python3 -m pip --version >/dev/null 2>&1 || die "pip for python3 not found: run 'make deps' (apt-get install python3-pip)"
  python3 -m pip download --quiet --no-deps metaworld==3.1.1 -d "$tmp" >"$tmp/pip.log" 2>&1 \
    || die "pip download metaworld==3.1.1 failed: $(tail -n 1 "$tmp/pip.log")"
  wheel="$tmp/metaworld-3.1.1-py3-none-any.whl"
  [ -f "$wheel" ] || die "pip download did not produce $(basename "$wheel")"
fi

got="$(sha256sum "$wheel" | awk '{print $1}')"
[ "$got" = "$pin" ] || die "sha256 of $(basename "$wheel") is $got, expected $pin (assets/metaworld-3.1.1.sha256)"

# Extract the scene and the closure of the files it references (includes,
# meshes, textures; XML comments ignored), preserving paths relative to
# metaworld/assets/ so the scene loads unchanged.
python3 - "$wheel" "$tmp/out" "$scene" <<'PY'
import os, posixpath, sys, zipfile
import xml.etree.ElementTree as ET

wheel, out, scene = sys.argv[1:4]
root = "metaworld/assets/"
zf = zipfile.ZipFile(wheel)
names = set(zf.namelist())
model_dir = posixpath.dirname(scene)  # MuJoCo resolves file= against the main model's directory
todo, seen = [scene], set()
while todo:
    rel = todo.pop()
    if rel in seen:
        continue
    if root + rel not in names:
        sys.exit(f"hammerlab assets: {rel} referenced by the scene is not in the wheel")
    seen.add(rel)
    if rel.endswith(".xml"):
        for el in ET.fromstring(zf.read(root + rel)).iter():
            f = el.get("file")
            if f:
                todo.append(posixpath.normpath(posixpath.join(model_dir, f)))
for rel in sorted(seen):
    path = os.path.join(out, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(zf.read(root + rel))
print(f"hammerlab assets: extracted {len(seen)} files (the scene + {len(seen) - 1} included) into assets/metaworld/")
PY

rm -rf "$dest"
mv "$tmp/out" "$dest"
