#!/usr/bin/env bash
# The kernel test rig: boots Debian's stock kernel in QEMU with an initramfs
# of busybox, the kernel modules asked for and statically linked test
# programs, runs the programs inside and exits 0 only if every one passed.
# This machine's kernel has no CAN, uinput, V4L2 or USB; Debian's has them
# all as modules. See tests/vm/README.md.
#
# Usage: bash tests/vm/run.sh [OPTION]...
#   --module NAME      load kernel module NAME (and what it depends on) at boot
#   --bin PKG:BIN      build binary BIN of cargo package PKG statically and run it
#   --exe PATH         run a prebuilt statically linked program
#   --file SRC:DEST    copy file or directory SRC to DEST inside the guest
#   --qemu ARG         one more QEMU argument (repeat for each word)
#   --timeout SECONDS  wall-clock limit of the VM (default 240)
#   --memory MB        guest memory (default 512)
# Environment: OMNISURF_VM_CACHE (default ~/.cache/omnisurf-vm) holds the
# kernel package; CARGO_TARGET_DIR as for cargo.
#
# Inside the guest a program may print `OMNISURF-VM-MONITOR <command>` on a
# line of its own: the rig sends <command> to the QEMU monitor (device_add,
# device_del, ...) so a test can plug and unplug emulated hardware.
#
# A missing tool, kernel package, module or program is a failure, never a skip.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"

die() { echo "vm: $*" >&2; exit 1; }

modules=() bins=() exes=() files=() qemu_extra=()
limit=240 memory=512
while [ $# -gt 0 ]; do
    case "$1" in
        --module) modules+=("$2"); shift 2 ;;
        --bin) bins+=("$2"); shift 2 ;;
        --exe) exes+=("$2"); shift 2 ;;
        --file) files+=("$2"); shift 2 ;;
        --qemu) qemu_extra+=("$2"); shift 2 ;;
        --timeout) limit="$2"; shift 2 ;;
        --memory) memory="$2"; shift 2 ;;
        -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
        *) die "unknown option $1 (see --help)" ;;
    esac
done
[ ${#bins[@]} -gt 0 ] || [ ${#exes[@]} -gt 0 ] || die "no test programs given (--bin or --exe)"

# --- tools: from apt when root, else a clear failure ----------------------
need=()
command -v qemu-system-x86_64 >/dev/null || need+=(qemu-system-x86)
[ -x /bin/busybox ] && /bin/busybox --list 2>/dev/null | grep -qx insmod && \
    ldd /bin/busybox 2>&1 | grep -q "not a dynamic" || need+=(busybox-static)
command -v cpio >/dev/null || need+=(cpio)
if [ ${#need[@]} -gt 0 ]; then
    [ "$(id -u)" = 0 ] || die "missing ${need[*]} and not root: apt-get install ${need[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi
rustup target list --installed | grep -qx x86_64-unknown-linux-gnu ||
    rustup target add x86_64-unknown-linux-gnu

# --- the kernel: Debian's current linux-image-*-amd64, cached -------------
cache="${OMNISURF_VM_CACHE:-${XDG_CACHE_HOME:-${HOME:-/root}/.cache}/omnisurf-vm}"
mkdir -p "$cache"
kernel_pkg() { apt-cache depends linux-image-amd64 2>/dev/null |
    awk '/Depends: linux-image-[0-9]/ {print $2; exit}'; }
pkg="$(kernel_pkg)"
if [ -z "$pkg" ]; then
    [ "$(id -u)" = 0 ] || die "apt knows no linux-image-amd64 and we are not root to apt-get update"
    apt-get update -qq
    pkg="$(kernel_pkg)"
fi
[ -n "$pkg" ] || die "apt offers no linux-image-amd64 package"
kdir="$cache/$pkg"
if [ ! -f "$kdir/.unpacked" ]; then
    # A new kernel version replaces the old one (each is ~400 MB unpacked).
    rm -rf "$cache"/linux-image-* "$cache/dl"
    mkdir -p "$cache/dl" "$kdir"
    (cd "$cache/dl" && apt-get download "$pkg" 2>&1 | grep -v "^W: Download is performed unsandboxed" || true)
    deb=$(ls "$cache"/dl/"$pkg"_*.deb 2>/dev/null | head -1)
    [ -n "$deb" ] || die "apt-get download $pkg failed"
    dpkg-deb -x "$deb" "$kdir"
    rm -rf "$cache/dl"
    touch "$kdir/.unpacked"
fi
kver="${pkg#linux-image-}"
vmlinuz="$kdir/boot/vmlinuz-$kver"
moddir="$kdir/lib/modules/$kver"
[ -f "$vmlinuz" ] && [ -d "$moddir" ] || die "$pkg has no vmlinuz-$kver or modules"

# --- modules in dependency order (from each .ko's own `depends=` field) ---
declare -A ko_path=() loaded=()
while IFS= read -r f; do
    n="${f##*/}"; n="${n%.ko}"; ko_path["${n//-/_}"]="$f"
done < <(find "$moddir/kernel" -name '*.ko')
order=()
add_module() {
    local name="${1//-/_}" dep deps
    [ -z "${loaded[$name]:-}" ] || return 0
    loaded[$name]=1
    if [ -z "${ko_path[$name]:-}" ]; then
        grep -q "/${name}.ko\$\|/${1}.ko\$" "$moddir/modules.builtin" && return 0
        die "kernel $kver has no module $1"
    fi
    deps="$(tr '\0' '\n' < "${ko_path[$name]}" | sed -n 's/^depends=//p' | head -1)"
    for dep in ${deps//,/ }; do add_module "$dep"; done
    order+=("$name")
}
for m in "${modules[@]}"; do add_module "$m"; done

# --- test programs, statically linked --------------------------------------
target_dir="${CARGO_TARGET_DIR:-$root/target}"
programs=()
for spec in "${bins[@]}"; do
    pkgname="${spec%%:*}" bin="${spec#*:}"
    [ -n "$pkgname" ] && [ -n "$bin" ] && [ "$pkgname" != "$spec" ] || die "--bin wants PKG:BIN, not $spec"
    RUSTFLAGS="-C target-feature=+crt-static" cargo build --release -q \
        --target x86_64-unknown-linux-gnu -p "$pkgname" --bin "$bin"
    programs+=("$target_dir/x86_64-unknown-linux-gnu/release/$bin")
done
programs+=("${exes[@]}")
for p in "${programs[@]}"; do
    [ -x "$p" ] || die "test program $p is missing"
    ! ldd "$p" 2>&1 | grep -q "=>" || die "$p is not statically linked (it needs shared libraries)"
done

# --- the initramfs -----------------------------------------------------------
work="$(mktemp -d "${TMPDIR:-/tmp}/omnisurf-vm.XXXXXX")"
catpid=""
cleanup() { [ -z "$catpid" ] || kill "$catpid" 2>/dev/null || true; rm -rf "$work"; }
trap cleanup EXIT
fs="$work/fs"
mkdir -p "$fs"/{bin,dev,proc,sys,tmp,run,etc/vm,lib/modules,tests}
cp /bin/busybox "$fs/bin/busybox"
: > "$fs/etc/vm/modules"
for m in "${order[@]}"; do
    cp "${ko_path[$m]}" "$fs/lib/modules/$m.ko"
    echo "$m" >> "$fs/etc/vm/modules"
done
: > "$fs/etc/vm/tests"
for p in "${programs[@]}"; do
    cp "$p" "$fs/tests/"
    basename "$p" >> "$fs/etc/vm/tests"
done
for spec in "${files[@]}"; do
    src="${spec%%:*}" dest="${spec#*:}"
    [ -e "$src" ] || die "--file: $src is missing"
    mkdir -p "$fs/$(dirname "$dest")"
    cp -r "$src" "$fs/$dest"
done
cat > "$fs/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin HOME=/tmp OMNISURF_VM=1
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
ip link set lo up
pass=0 fail=0
while read -r m; do
    if ! insmod "/lib/modules/$m.ko"; then
        echo "OMNISURF-VM-RESULT insmod:$m FAIL"
        fail=$((fail + 1))
    fi
done < /etc/vm/modules
while read -r t; do
    echo "OMNISURF-VM-START $t"
    (cd /tests && "./$t") </dev/null
    rc=$?
    if [ "$rc" = 0 ]; then
        echo "OMNISURF-VM-RESULT $t PASS"
        pass=$((pass + 1))
    else
        echo "OMNISURF-VM-RESULT $t FAIL (exit $rc)"
        fail=$((fail + 1))
    fi
done < /etc/vm/tests
echo "OMNISURF-VM-DONE pass=$pass fail=$fail"
sync
poweroff -f
EOF
chmod +x "$fs/init"
(cd "$fs" && find . | cpio -o -H newc --quiet | gzip -1) > "$work/initrd.gz"

# --- boot ----------------------------------------------------------------------
mon="$work/monitor"
mkfifo "$mon.in" "$mon.out"
log="$work/console.log"
: > "$log"
echo "vm: booting $pkg with modules [${order[*]}] and tests [$(tr '\n' ' ' < "$fs/etc/vm/tests")]"
t0=$(date +%s)
# QEMU opens both monitor pipes read-write, so neither open blocks; its
# replies are drained into a file so it never stalls on a full pipe. The
# serial console is read line by line as it comes, to pass monitor requests.
cat "$mon.out" > "$work/monitor.log" 2>/dev/null < /dev/null &
catpid=$!
{
    rc=0
    timeout "$limit" qemu-system-x86_64 -m "$memory" -smp 1 \
        -kernel "$vmlinuz" -initrd "$work/initrd.gz" \
        -append "console=ttyS0 panic=-1 quiet" \
        -display none -serial stdio -monitor "pipe:$mon" -no-reboot \
        "${qemu_extra[@]}" < /dev/null 2>"$work/qemu.err" || rc=$?
    echo "$rc" > "$work/qemu.rc"
} | while IFS= read -r line; do
    line="${line%$'\r'}"
    printf '%s\n' "$line" >> "$log"
    printf '  | %s\n' "$line"
    case "$line" in
        OMNISURF-VM-MONITOR\ *)
            printf '%s\n' "${line#OMNISURF-VM-MONITOR }" > "$mon.in" ;;
    esac
done
qrc="$(cat "$work/qemu.rc" 2>/dev/null || echo missing)"
echo "vm: QEMU exited with $qrc after $(( $(date +%s) - t0 )) s"
[ "$qrc" = 124 ] && echo "vm: the VM ran past the $limit s limit" >&2
[ -s "$work/qemu.err" ] && sed 's/^/vm: qemu: /' "$work/qemu.err" >&2

# --- verdict: every program PASS, the DONE line present, no failure --------------
status=0
grep -q "^OMNISURF-VM-DONE pass=[0-9]* fail=0\$" "$log" || status=1
while read -r t; do
    grep -qx "OMNISURF-VM-RESULT $t PASS" "$log" || { echo "vm: $t did not pass" >&2; status=1; }
done < "$fs/etc/vm/tests"
if [ "$status" = 0 ]; then
    echo "vm: all $(wc -l < "$fs/etc/vm/tests") test program(s) passed"
else
    echo "vm: FAILED (see the console above)" >&2
fi
exit "$status"
