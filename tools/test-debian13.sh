#!/usr/bin/env bash
# Run the README's two commands on Debian 13 (FreeCAD 1.0, Python 3.13) from a Debian 12
# machine: a debootstrap chroot made from Debian's packages, a fresh clone of this checkout's
# HEAD in it (with ../shared beside it, as CI has), an empty pip cache. As root; not part of CI
# (the apt install of FreeCAD alone takes ~7 min).
#
#   bash tools/test-debian13.sh [CHROOT_DIR]      default /var/tmp/moldtools-debian13
#
# The chroot is kept (a second run skips debootstrap); the clone in it is made anew each run.
# Logs: CHROOT_DIR/root/setup+demo.log and test.log; the totals are printed at the end.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
root="${1:-/var/tmp/moldtools-debian13}"
suite=trixie
[ "$(id -u)" = 0 ] || { echo "test-debian13: run as root (debootstrap, chroot, mounts)"; exit 2; }
command -v debootstrap >/dev/null || { apt-get update -qq; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null; }

# the Debian mirror this machine's apt already uses (so nothing here names a host)
mirror=$(sed -n 's/^URIs: *\([^ ]*\/debian\)$/\1/p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | head -1)
[ -n "$mirror" ] || mirror=$(awk '$1 == "deb" && $2 ~ /\/debian$/ {print $2; exit}' /etc/apt/sources.list 2>/dev/null)
[ -n "$mirror" ] || { echo "test-debian13: no Debian mirror found in this machine's apt sources"; exit 2; }

if [ ! -x "$root/usr/bin/apt-get" ]; then
    echo "test-debian13: debootstrap $suite into $root"
    debootstrap --variant=minbase --include=ca-certificates,git "$suite" "$root" "$mirror" >/dev/null
fi

# this machine's network set-up, so apt and pip inside reach the same registries
cp /etc/resolv.conf "$root/etc/resolv.conf"
cp /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/certs/ca-certificates.crt"
for f in /etc/apt/apt.conf.d/99*; do [ -f "$f" ] && cp "$f" "$root/etc/apt/apt.conf.d/"; done
[ -f /etc/pip.conf ] && cp /etc/pip.conf "$root/etc/pip.conf"
[ -d /etc/xdg/pip ] && mkdir -p "$root/etc/xdg" && cp -r /etc/xdg/pip "$root/etc/xdg/"

mounts=(dev dev/pts dev/shm proc sys)
cleanup() {
    for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do
        mountpoint -q "$root/${mounts[i]}" && umount -l "$root/${mounts[i]}" || true
    done
}
trap cleanup EXIT
for m in "${mounts[@]}"; do
    mkdir -p "$root/$m"
    mountpoint -q "$root/$m" || mount --bind "/$m" "$root/$m"
done

# a fresh clone of HEAD, and shared/ beside it read-only as CI has it
rm -rf "$root/root/work"
mkdir -p "$root/root/work"
git clone -q "$here" "$root/root/work/main"
if [ -d "$here/../shared" ]; then
    cp -r "$here/../shared" "$root/root/work/shared"
    chmod -R a-w "$root/root/work/shared"
fi
rm -rf "$root/root/.cache/pip" "$root/root/.local/share/FreeCAD"

# the README's two commands, as written, from its first lines
cmd1=$(sed -n '3p' "$here/README.md" | sed 's/^ *//')
cmd2=$(sed -n '4p' "$here/README.md" | sed 's/^ *//')
run() {  # run "$1" in the clone inside the chroot, timed, output to log $2
    local start=$SECONDS rc=0
    chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
        LANG=C.UTF-8 CI="${CI:-}" bash -c "cd /root/work/main && $1" >"$root/root/$2" 2>&1 || rc=$?
    echo "test-debian13: '$1' exit $rc in $((SECONDS - start)) s (log $root/root/$2)"
    return $rc
}
status=0
run "$cmd1" setup+demo.log || status=$?
tail -n 5 "$root/root/setup+demo.log"
run "$cmd2" test.log || status=$?
tail -n 3 "$root/root/test.log"
chroot "$root" bash -c "dpkg-query -W -f='freecad \${Version}\n' freecad; python3 --version" || true
exit $status
