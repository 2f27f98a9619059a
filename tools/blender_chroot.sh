#!/usr/bin/env bash
# A real Blender binary for tests: Debian trixie's `blender` package (4.3, Python 3.13, system
# Embree 4.3) in a debootstrap chroot cached under build/blender-chroot/ (~1.8 GB, ~1.5 min to
# build here). Debian 12 has no Blender >= 4.2, the manifest's minimum.
#
#   tools/blender_chroot.sh ensure          build the chroot unless it is there (exit 3: cannot here,
#                                           exit 1: the build failed)
#   tools/blender_chroot.sh run CMD [ARG..] run CMD inside it: the repository is mounted at /vxpg,
#                                           $VXPG_SCRATCH (if set) at /scratch
#
# `run` enters private mount and PID namespaces (unshare), so /proc, /sys, /dev/shm and the bind
# mounts vanish with the command (nothing stays mounted under build/: an `rm -rf build` can never
# reach the host's /dev or /sys), and every process it started (Xvfb, Blender) is killed when it
# ends or is killed.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
DIR="${VXPG_CHROOT:-$ROOT/build/blender-chroot}"
RFS="$DIR/root"
SUITE=trixie
# The Debian archive this machine's apt already uses (override: VXPG_DEBIAN_MIRROR).
apt_mirror() {
  cat /etc/apt/sources.list.d/*.sources /etc/apt/sources.list 2>/dev/null | grep -E '^(URIs:|deb )' \
    | grep -v security | grep -ohE 'https?://[^ ]+' | head -1 || true  # (missing files: no mirror)
}
MIRROR="${VXPG_DEBIAN_MIRROR:-$(apt_mirror)}"
# python3-numpy: Debian's Blender runs the system Python, official builds bundle numpy.
PACKAGES="blender python3-numpy xvfb xauth x11-apps imagemagick libgl1-mesa-dri"
STAMP="$DIR/.ready-$(echo "$SUITE $PACKAGES" | sha256sum | cut -c1-12)"

# exit 3: this machine cannot build or enter a chroot at all (the tests skip, saying why);
# exit 1: it could, and something failed (the tests fail).
cannot() { echo "blender_chroot: cannot build the Blender chroot here: $*" >&2; exit 3; }
fail() { echo "blender_chroot: $*" >&2; exit 1; }

ensure() {
  [ -f "$STAMP" ] && return 0
  [ "$(id -u)" = 0 ] || cannot "debootstrap and chroot need root (running as uid $(id -u))"
  command -v unshare >/dev/null || cannot "unshare (util-linux) is missing"
  if ! command -v debootstrap >/dev/null; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null) \
      || cannot "debootstrap is not installed and apt-get could not install it"
  fi
  [ -n "$MIRROR" ] || cannot "no Debian archive in /etc/apt sources (set VXPG_DEBIAN_MIRROR)"
  rm -rf --one-file-system "$DIR.tmp" && mkdir -p "$DIR.tmp"
  echo "blender_chroot: debootstrap $SUITE -> $DIR (about a minute)" >&2
  # In a private mount namespace too: the /proc and /sys debootstrap mounts go with it.
  unshare --mount --propagation private -- debootstrap --variant=minbase "$SUITE" "$DIR.tmp/root" "$MIRROR" \
      > "$DIR.tmp/debootstrap.log" 2>&1 \
    || { tail -20 "$DIR.tmp/debootstrap.log" >&2; fail "debootstrap $SUITE failed (log above)"; }
  cp /etc/resolv.conf "$DIR.tmp/root/etc/resolv.conf"
  echo "blender_chroot: apt-get install $PACKAGES" >&2
  RFS="$DIR.tmp/root" enter sh -c "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      --no-install-recommends $PACKAGES" > "$DIR.tmp/apt.log" 2>&1 \
    || { tail -20 "$DIR.tmp/apt.log" >&2; fail "installing Blender in the chroot failed (log above)"; }
  RFS="$DIR.tmp/root" enter blender --version > "$DIR.tmp/version.txt" 2>&1 \
    || { cat "$DIR.tmp/version.txt" >&2; fail "the chroot's blender does not start"; }
  rm -rf --one-file-system "$DIR" && mv "$DIR.tmp" "$DIR"
  touch "$STAMP"
}

# enter CMD...: run CMD in $RFS inside a private mount namespace.
enter() {
  local scratch="${VXPG_SCRATCH:-}"
  unshare --mount --propagation private --pid --fork --kill-child -- /bin/bash -c '
    set -e
    R="$1"; repo="$2"; scratch="$3"; shift 3
    mount -t proc proc "$R/proc"
    mount -t sysfs -o ro sysfs "$R/sys"
    mount -t tmpfs -o size=2g tmpfs "$R/dev/shm"
    mount -t tmpfs -o size=4g tmpfs "$R/tmp"  # a fresh /tmp: no stale X locks or sockets
    mkdir -p "$R/vxpg" "$R/scratch"
    [ -e "$R/etc/mtab" ] || ln -s /proc/self/mounts "$R/etc/mtab"  # Blender lists mounted file systems
    mount --bind "$repo" "$R/vxpg"
    if [ -n "$scratch" ]; then mount --bind "$scratch" "$R/scratch"; fi
    exec chroot "$R" /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/bin HOME=/root LANG=C.UTF-8 \
      ${DISPLAY:+"DISPLAY=$DISPLAY"} ${BLENDER_USER_RESOURCES:+"BLENDER_USER_RESOURCES=$BLENDER_USER_RESOURCES"} "$@"
  ' enter "$RFS" "$ROOT" "$scratch" "$@"
}

case "${1:-}" in
  ensure) ensure ;;
  run) shift; [ -f "$STAMP" ] || { echo "blender_chroot: not built yet (tools/blender_chroot.sh ensure)" >&2; exit 3; }
       enter "$@" ;;
  *) echo "usage: $0 ensure | run CMD [ARG...]" >&2; exit 2 ;;
esac
