#!/usr/bin/env bash
# Opt-in (make test-arm64): the TensorFlow-free tests on linux aarch64, in an arm64 Debian root run
# under qemu-user. Needs root and Debian's qemu-user-static, binfmt-support and debootstrap.
# The root is built once (ARM64_ROOT, default /var/tmp/navseg-arm64) and reused.
set -euo pipefail
cd "$(dirname "$0")/.."
root=${ARM64_ROOT:-/var/tmp/navseg-arm64}
if [ ! -e /proc/sys/fs/binfmt_misc/register ]; then
  mount binfmt_misc -t binfmt_misc /proc/sys/fs/binfmt_misc
fi
update-binfmts --enable qemu-aarch64 >/dev/null 2>&1 || true
if [ ! -x "$root/usr/bin/python3" ]; then
  debootstrap --arch=arm64 --foreign --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
    bookworm "$root"
  chroot "$root" /debootstrap/debootstrap --second-stage
fi
cp /etc/resolv.conf "$root/etc/resolv.conf"
# The host's certificate bundle, so that a TLS proxy the host trusts is trusted inside the root too.
cp /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/certs/host-ca-certificates.crt"
rm -rf "$root/navseg" && mkdir -p "$root/navseg"
git ls-files -z | tar --null -T - -cf - | tar -xf - -C "$root/navseg"   # the working tree's tracked files
mountpoint -q "$root/proc" || mount -t proc proc "$root/proc"
trap 'umount "$root/proc" 2>/dev/null || true' EXIT
chroot "$root" /usr/bin/env -i PATH=/usr/bin:/bin HOME=/root PIP_CERT=/etc/ssl/certs/host-ca-certificates.crt \
    SSL_CERT_FILE=/etc/ssl/certs/host-ca-certificates.crt /bin/bash -c '
  set -e; cd /navseg; uname -m
  [ -x /venv/bin/python ] || python3 -m venv /venv
  /venv/bin/pip install -q . pytest pytest-xdist
  /venv/bin/pip list 2>/dev/null | grep -iE "ai-edge-litert|numpy|opencv"
  /venv/bin/python -m pytest tests/lite -p no:cacheprovider -n 0'
