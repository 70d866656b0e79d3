#!/usr/bin/env bash
# Fetches hammerlab's third-party scenes from PyPI wheels, each checked against
# a pinned sha256, into git-ignored folders under assets/ (see assets/README.md):
#   metaworld/  Meta-World 3.1.1: the Sawyer hammer scene and what it references
#   fetch/      Gymnasium-Robotics 1.4.2: the Fetch scenes, their meshes and textures
#   hand/       Gymnasium-Robotics 1.4.2: the Shadow hand (manipulate_block) and its meshes
#   dm_control/ dm-control 1.0.53: suite/quadruped.xml and suite/common/
#   physics/    MuJoCo 2.2.2's own build (the mujoco==2.2.2 cp310 manylinux wheel):
#               libmujoco.so.2.2.2 with AVX, opt-in (`make fast-physics`), not in the default set
# Idempotent: when a folder is there, its MANIFEST.sha256 is checked (a missing or
# changed file is one line naming it) and nothing is downloaded.
# Usage: assets/fetch.sh [metaworld|fetch|hand|dm_control|physics ...]   (default: the four scene sets)
# Env: HAMMERLAB_WHEELS=DIR takes the wheels from DIR instead of pip (the checksum
#      is still checked); HAMMERLAB_WHEEL=FILE does the same for Meta-World alone.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
die() { echo "hammerlab assets: $*" >&2; exit 1; }

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# wheel PKG VERSION FILE -> prints the path of the verified wheel
wheel() {
  local pkg="$1" ver="$2" file="$3" path="" pin got
  pin="$(awk '{print $1}' "$here/$pkg-$ver.sha256")"
  if [ "$pkg" = metaworld ] && [ -n "${HAMMERLAB_WHEEL:-}" ]; then
    path="$HAMMERLAB_WHEEL"
  elif [ -n "${HAMMERLAB_WHEELS:-}" ] && [ -f "$HAMMERLAB_WHEELS/$file" ]; then
    path="$HAMMERLAB_WHEELS/$file"
  elif [ -f "$tmp/$file" ]; then
    path="$tmp/$file"
  else
    command -v python3 >/dev/null 2>&1 || die "python3 not found: run 'make deps' (apt-get install python3 python3-pip)"
    python3 -m pip --version >/dev/null 2>&1 || die "pip for python3 not found: run 'make deps' (apt-get install python3-pip)"
    # The MuJoCo wheel holds a compiled library: ask for the one pinned build
    # (CPython 3.10, manylinux2014 x86-64) whatever this machine's Python is.
    local only=()
    [ "$pkg" = mujoco ] && only=(--only-binary=:all: --python-version 3.10 --platform manylinux2014_x86_64)
    python3 -m pip download --quiet --no-deps "${only[@]}" "$pkg==$ver" -d "$tmp" >"$tmp/pip.log" 2>&1 \
      || die "pip download $pkg==$ver failed: $(tail -n 1 "$tmp/pip.log")"
    path="$tmp/$file"
    [ -f "$path" ] || die "pip download $pkg==$ver did not produce $file"
  fi
  got="$(sha256sum "$path" | awk '{print $1}')"
  [ "$got" = "$pin" ] || die "sha256 of $file is $got, expected $pin (assets/$pkg-$ver.sha256)"
  echo "$path"
}

# check DEST: 0 when DEST/MANIFEST.sha256 exists and every file matches; dies naming
# the first missing or changed file otherwise; 1 when DEST or its manifest is absent.
check() {
  local dest="$here/$1" bad what
  [ -d "$dest" ] || return 1
  [ -f "$dest/MANIFEST.sha256" ] || return 1  # an older fetch, or an interrupted one: fetch again
  bad="$(cd "$dest" && sha256sum --quiet -c MANIFEST.sha256 2>/dev/null | head -n 1 || true)"
  [ -z "$bad" ] && return 0
  case "$bad" in *"open or read") what=missing ;; *) what="changed since it was fetched" ;; esac
  die "assets/$1/${bad%%: *} is $what: remove assets/$1/ and run 'make assets'"
}

# extract WHEEL ROOT DEST NAME MODE ENTRY...: MODE closure walks the file= references of
# each ENTRY scene (paths kept relative to ROOT); MODE tree copies each ENTRY file
# or folder whole. Writes DEST/MANIFEST.sha256.
extract() {
  python3 - "$@" <<'PY'
import hashlib, os, posixpath, sys, zipfile
import xml.etree.ElementTree as ET

wheel, root, dest, name, mode, *entries = sys.argv[1:]
zf = zipfile.ZipFile(wheel)
names = set(zf.namelist())
seen = set()
if mode == "closure":
    for scene in entries:
        model_dir = posixpath.dirname(scene)  # MuJoCo resolves file= against the main model's directory
        todo = [scene]
        while todo:
            rel = todo.pop()
            if rel in seen:
                continue
            if root + rel not in names:
                sys.exit(f"hammerlab assets: {rel} referenced by {scene} is not in {os.path.basename(wheel)}")
            seen.add(rel)
            if rel.endswith(".xml"):
                for el in ET.fromstring(zf.read(root + rel)).iter():
                    f = el.get("file")
                    if f:
                        todo.append(posixpath.normpath(posixpath.join(model_dir, f)))
else:
    for e in entries:
        hits = [n[len(root):] for n in names if n == root + e or n.startswith(root + e.rstrip("/") + "/")]
        hits = [h for h in hits if not h.endswith("/") and not h.endswith(".py")]
        if not hits:
            sys.exit(f"hammerlab assets: {e} is not in {os.path.basename(wheel)}")
        seen.update(hits)
lines = []
for rel in sorted(seen):
    data = zf.read(root + rel)
    path = os.path.join(dest, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(data)
    lines.append(f"{hashlib.sha256(data).hexdigest()}  {rel}\n")
with open(os.path.join(dest, "MANIFEST.sha256"), "w") as fh:
    fh.writelines(lines)
print(f"hammerlab assets: extracted {len(seen)} files into assets/{name}/")
PY
}

# fetch NAME PKG VERSION WHEELFILE ROOT MODE ENTRY...
fetch() {
  local name="$1" pkg="$2" ver="$3" file="$4" root="$5" mode="$6" w
  shift 6
  check "$name" && return 0
  w="$(wheel "$pkg" "$ver" "$file")"
  rm -rf "$tmp/out"
  mkdir -p "$tmp/out"
  extract "$w" "$root" "$tmp/out" "$name" "$mode" "$@" || exit 1
  rm -rf "$here/$name"
  mv "$tmp/out" "$here/$name"
}

GR=gymnasium_robotics-1.4.2-py3-none-any.whl
MJ=mujoco-2.2.2-cp310-cp310-manylinux_2_17_x86_64.manylinux2014_x86_64.whl
want=("$@")
[ ${#want[@]} -gt 0 ] || want=(metaworld fetch hand dm_control)
for w in "${want[@]}"; do
  case "$w" in
    metaworld) fetch metaworld metaworld 3.1.1 metaworld-3.1.1-py3-none-any.whl metaworld/assets/ closure sawyer_xyz/sawyer_hammer.xml ;;
    fetch) fetch fetch gymnasium_robotics 1.4.2 "$GR" gymnasium_robotics/envs/assets/ tree fetch stls/fetch textures/block.png LICENSE.md ;;
    hand) fetch hand gymnasium_robotics 1.4.2 "$GR" gymnasium_robotics/envs/assets/ tree hand stls/hand textures LICENSE.md ;;
    dm_control) fetch dm_control dm_control 1.0.53 dm_control-1.0.53-py3-none-any.whl dm_control/ tree suite/quadruped.xml suite/common ;;
    physics) fetch physics mujoco 2.2.2 "$MJ" mujoco/ tree libmujoco.so.2.2.2 ;;
    *) die "unknown asset set '$w' (metaworld, fetch, hand, dm_control, physics)" ;;
  esac
done
