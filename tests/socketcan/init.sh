#!/bin/busybox sh
# /init of the hil-rig SocketCAN test VM (built into the initramfs by tests/socketcan/run-in-vm).
#
# The initramfs holds only busybox, this script and the kernel modules listed in /modules.order
# (virtio PCI, 9p, can, can-raw, can-dev, vcan ... in dependency order). The script:
#   1. loads the modules, creates vcan0 (mtu 72: CAN FD capable) and raises it and lo;
#   2. mounts the host's root file system over 9p (mount tag from hilrig.tag=) on /mnt,
#      with the guest's own /proc /sys /dev (/dev/shm, /dev/pts) and a tmpfs on DIR/tmp;
#   3. chroots there and runs the job script the host wrote (hilrig.job=DIR: DIR/job.sh),
#      i.e. the project's own .venv Python with pytest -m socketcan;
#   4. writes the job's exit code to DIR/rc (read by the host) and powers off.
# Lines of its own start with "hil-rig-vm:"; everything else on the console is the job's output.
# Template note: @MODULES_DIR@ is replaced when the initramfs is built.

/bin/busybox mkdir -p /proc /sys /dev /mnt /tmp /bin /sbin /usr/bin /usr/sbin
/bin/busybox --install -s
export PATH=/bin:/sbin:/usr/bin:/usr/sbin

say() { echo "hil-rig-vm: $*"; }
halt() {
    sync
    poweroff -f
    sleep 5
    echo o >/proc/sysrq-trigger  # should not get here
}
die() { say "ERROR: $*"; [ -n "$JOB" ] && [ -d "/mnt$JOB" ] && echo 125 >"/mnt$JOB/rc"; halt; }

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null

JOB=
TAG=hostroot
for arg in $(cat /proc/cmdline); do
    case "$arg" in
        hilrig.job=*) JOB="${arg#hilrig.job=}" ;;
        hilrig.tag=*) TAG="${arg#hilrig.tag=}" ;;
    esac
done

for m in $(cat /modules.order); do
    insmod "@MODULES_DIR@/$m" || die "insmod $m failed"
done

ip link set lo up
ip link add dev vcan0 type vcan || die "cannot create vcan0"
ip link set vcan0 mtu 72 || die "cannot set vcan0 mtu 72 (CAN FD)"
ip link set vcan0 up || die "cannot raise vcan0"

mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000,cache=loose "$TAG" /mnt \
    || die "cannot mount the host root (9p tag $TAG)"
mount --bind /proc /mnt/proc && mount --bind /sys /mnt/sys && mount --bind /dev /mnt/dev \
    || die "cannot bind /proc /sys /dev into the host root"
mkdir -p /mnt/dev/shm /mnt/dev/pts
mount -t tmpfs -o mode=1777 tmpfs /mnt/dev/shm
mount -t devpts devpts /mnt/dev/pts

[ -n "$JOB" ] && [ -f "/mnt$JOB/job.sh" ] || die "no job script (hilrig.job=$JOB)"
# the guest's own temporary files (TMPDIR of the job): not on the host, which stays untouched
# (its /tmp may hold the checkout, e.g. a CI clone)
mount -t tmpfs -o mode=1777 tmpfs "/mnt$JOB/tmp" || die "cannot mount a tmpfs on $JOB/tmp"
say "guest up: kernel $(uname -r), vcan0 $(cat /sys/class/net/vcan0/mtu) mtu, $(grep -c ^processor /proc/cpuinfo) cpu(s)"

chroot /mnt /bin/sh "$JOB/job.sh" </dev/null
rc=$?
echo "$rc" >"/mnt$JOB/rc.tmp" && mv "/mnt$JOB/rc.tmp" "/mnt$JOB/rc"
say "job exit code $rc"
umount "/mnt$JOB/tmp" /mnt/dev/pts /mnt/dev/shm /mnt/dev /mnt/sys /mnt/proc 2>/dev/null
halt
