# tests/kernel/gpio_init_snippet.sh - sourced (". /gpio_init_snippet.sh") by
# the test guest's /init (busybox sh, /proc /sys /dev already mounted):
# load configfs + the out-of-tree gpio-sim.ko from /lib/modules, mount
# configfs, create gpio-sim chip0 with one bank of 8 named lines (sfm0..sfm7)
# and make it live. Exports
#   GPIO_CHIP  the character device, e.g. /dev/gpiochip0
#   GPIO_SIM   the simulator's sysfs folder holding sim_gpioK/{value,pull},
#              e.g. /sys/devices/platform/gpio-sim.0/gpiochip0
# and prints them. On failure both are empty and GPIO_ERR says why (printed).
# Never exits (it runs inside PID 1); defines nothing else it leaves behind.

gpio_sim_setup() {
    GPIO_CHIP=""
    GPIO_SIM=""
    GPIO_ERR=""
    if [ ! -d /sys/module/configfs ]; then
        insmod /lib/modules/configfs.ko || { GPIO_ERR="insmod configfs.ko failed"; return 1; }
    fi
    if ! grep -q ' /sys/kernel/config configfs ' /proc/mounts; then
        mount -t configfs none /sys/kernel/config || { GPIO_ERR="mount configfs failed"; return 1; }
    fi
    if [ ! -d /sys/module/gpio_sim ]; then
        insmod /lib/modules/gpio-sim.ko || { GPIO_ERR="insmod gpio-sim.ko failed"; return 1; }
    fi
    local c=/sys/kernel/config/gpio-sim/chip0 i=0 dev chip n
    [ -d /sys/kernel/config/gpio-sim ] || { GPIO_ERR="no gpio-sim in configfs"; return 1; }
    mkdir -p "$c/bank0" || { GPIO_ERR="mkdir $c/bank0 failed"; return 1; }
    if [ "$(cat "$c/live")" != 1 ]; then
        echo 8 >"$c/bank0/num_lines" || { GPIO_ERR="setting num_lines failed"; return 1; }
        while [ $i -lt 8 ]; do
            mkdir -p "$c/bank0/line$i" && echo "sfm$i" >"$c/bank0/line$i/name" ||
                { GPIO_ERR="naming line $i failed"; return 1; }
            i=$((i + 1))
        done
        echo 1 >"$c/live" || { GPIO_ERR="setting chip0 live failed"; return 1; }
    fi
    dev=$(cat "$c/dev_name")
    chip=$(cat "$c/bank0/chip_name")
    [ -n "$dev" ] && [ -n "$chip" ] || { GPIO_ERR="chip0 live but no dev_name/chip_name"; return 1; }
    n=0
    while [ ! -c "/dev/$chip" ] && [ $n -lt 50 ]; do sleep 0.1; n=$((n + 1)); done
    [ -c "/dev/$chip" ] || { GPIO_ERR="/dev/$chip did not appear"; return 1; }
    [ -f "/sys/devices/platform/$dev/$chip/sim_gpio0/value" ] ||
        { GPIO_ERR="no /sys/devices/platform/$dev/$chip/sim_gpio0/value"; return 1; }
    GPIO_CHIP=/dev/$chip
    GPIO_SIM=/sys/devices/platform/$dev/$chip
    return 0
}

if gpio_sim_setup; then
    echo "guest: gpio-sim live: GPIO_CHIP=$GPIO_CHIP GPIO_SIM=$GPIO_SIM"
else
    echo "guest: gpio-sim not available: $GPIO_ERR"
fi
export GPIO_CHIP GPIO_SIM GPIO_ERR
unset -f gpio_sim_setup
