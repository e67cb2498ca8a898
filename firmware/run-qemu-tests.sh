#!/usr/bin/env bash
# run-qemu-tests.sh - build the RFPT controller for the Cortex-M7 and replay the golden vectors
# of each scenario on QEMU's mps2-an500 board, in double and in float.
#
# usage: firmware/run-qemu-tests.sh [--vectors DIR] [--build DIR] [--joints-tolerance X]
#                                   [--verbose]
#
#   --vectors DIR  one sub-folder per scenario holding rfpt_config.h and vectors.bin, as
#                  written by `rfpt export c SCENARIO --out DIR/NAME --golden` (one axis, or a
#                  robot: n-joint vectors, the header's RFPT_CONFIG_N_JOINTS > 1).  Default:
#                  firmware/build/vectors, generated when absent (needs python3 with rfpt
#                  importable; src/ is put on PYTHONPATH): the one-axis set of
#                  `rfpt export golden-set`, the benchmark arm (arm2_benchmark) and, when
#                  pinocchio and example-robot-data are installed, the UR5 with its rigid-body
#                  table (firmware/scenarios/ur5_table_model.toml).
#   --build DIR    where the ELF files go (default firmware/build/target).
#   --joints-tolerance X
#                  the float build's tolerance for n-joint vectors, of each run's full-scale
#                  torque (default 2e-2, rfpt.export._robot_golden.URDF_FLOAT_TOLERANCE); the
#                  double build must be bit-equal.
#   --verbose      print each run's line (scenario, precision, error, stack, fingerprint).
#
# Prints one line "N vectors matched, max relative error E (...)" and exits 0 when every cycle
# of every run matched; exits 1 on any mismatch, 2 on a build or run error, and 77 when the
# toolchain (arm-none-eabi-gcc, qemu-system-arm) is absent.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/.." && pwd)"
VECTORS=""
BUILD="$HERE/build/target"
VERBOSE=0
JOINTS_TOLERANCE=2e-2
while [ $# -gt 0 ]; do
    case "$1" in
        --vectors) VECTORS="$2"; shift 2 ;;
        --build) BUILD="$2"; shift 2 ;;
        --joints-tolerance) JOINTS_TOLERANCE="$2"; shift 2 ;;
        --verbose|-v) VERBOSE=1; shift ;;
        -h|--help) sed -n '2,26p' "$0"; exit 0 ;;
        *) echo "run-qemu-tests.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done

CC=arm-none-eabi-gcc
SIZE=arm-none-eabi-size
QEMU=qemu-system-arm
for tool in "$CC" "$SIZE" "$QEMU"; do
    if ! command -v "$tool" >/dev/null 2>&1; then
        echo "run-qemu-tests.sh: $tool not found (apt-get install gcc-arm-none-eabi" \
             "libnewlib-arm-none-eabi qemu-system-arm)" >&2
        exit 77
    fi
done

if [ -z "$VECTORS" ]; then
    VECTORS="$HERE/build/vectors"
    if [ ! -d "$VECTORS" ]; then
        export PYTHONPATH="$ROOT/src${PYTHONPATH:+:$PYTHONPATH}"
        python3 -m rfpt.cli export golden-set --out "$VECTORS" >/dev/null || exit 2
        robots="$VECTORS.robots"  # the robots' folders, moved in once all are written
        rm -rf "$robots"
        mkdir -p "$robots"
        python3 -m rfpt.cli export c arm2_benchmark --out "$robots/arm2_benchmark" \
            --golden >/dev/null || exit 2
        if python3 -c "import pinocchio; from rfpt.plants._urdf import example_robot_data_path
example_robot_data_path('ur_description/urdf/ur5_robot.urdf')" 2>/dev/null; then
            python3 -m rfpt.cli export c "$HERE/scenarios/ur5_table_model.toml" \
                --out "$robots/ur5_table_model" --golden >/dev/null || exit 2
        else
            echo "run-qemu-tests.sh: pinocchio or example-robot-data absent: no UR5 vectors" >&2
        fi
        mv "$robots"/* "$VECTORS"/ && rmdir "$robots"
    fi
fi

ARCH=(-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb)
CFLAGS=(-std=c99 -O2 -g -Wall -Wextra -Werror -ffunction-sections -fdata-sections
        -ffp-contract=off -fstack-usage)
mkdir -p "$BUILD"

total=0
worst_double=0
worst_float=0
failed=0
lines=()
shopt -s nullglob
dirs=("$VECTORS"/*/)
if [ ${#dirs[@]} -eq 0 ]; then
    echo "run-qemu-tests.sh: no scenario folders in $VECTORS" >&2
    exit 2
fi
for dir in "${dirs[@]}"; do
    name="$(basename "$dir")"
    if [ ! -f "$dir/rfpt_config.h" ] || [ ! -f "$dir/vectors.bin" ]; then
        echo "run-qemu-tests.sh: $dir lacks rfpt_config.h or vectors.bin" >&2
        exit 2
    fi
    joints="$(sed -n 's/^#define RFPT_CONFIG_N_JOINTS \([0-9]*\)$/\1/p' "$dir/rfpt_config.h")"
    for precision in double float; do
        out="$BUILD/$name/$precision"
        mkdir -p "$out"
        defs=(-DRFPT_SCENARIO_LABEL="\"$name\"")
        # n-joint vectors: the float build passes within the tolerance (exit 0), the double
        # build only bit-equal
        [ "${joints:-1}" -gt 1 ] && [ "$precision" = float ] && \
            defs+=(-DRFPT_JOINTS_TOLERANCE="$JOINTS_TOLERANCE")
        # the compile-time limits the configuration needs (RFPT_MAX_JOINTS ...), every file
        read -r -a limits <<<"$(sed -n 's/^#define RFPT_CONFIG_CFLAGS "\(.*\)"$/\1/p' \
            "$dir/rfpt_config.h")"
        defs+=("${limits[@]}")
        [ "$precision" = float ] && defs+=(-DRFPT_USE_FLOAT)
        inc=(-I"$HERE/include" -I"$dir" -I"$HERE/target")
        # the firmware sources the configuration links besides rfpt.c (the rigid-body table's
        # RNEA when its model is a URDF robot's: RFPT_CONFIG_SOURCES)
        read -r -a extra <<<"$(sed -n 's/^#define RFPT_CONFIG_SOURCES "\(.*\)"$/\1/p' \
            "$dir/rfpt_config.h")"
        srcs=("$HERE/src/rfpt.c")
        for s in "${extra[@]}"; do srcs+=("$HERE/$s"); done
        objs=()
        for src in "${srcs[@]}" "$HERE/target/main.c" "$HERE/target/startup.c" \
                   "$HERE/target/semihost.c"; do
            obj="$out/$(basename "${src%.c}").o"
            (cd "$out" && "$CC" "${ARCH[@]}" "${CFLAGS[@]}" "${defs[@]}" "${inc[@]}" \
                -c "$src" -o "$obj") || exit 2
            objs+=("$obj")
        done
        "$CC" "${ARCH[@]}" -DVECTORS_BIN="\"$dir/vectors.bin\"" -c "$HERE/target/vectors.S" \
            -o "$out/vectors.o" || exit 2
        "$CC" "${ARCH[@]}" -nostartfiles --specs=nano.specs --specs=nosys.specs \
            -T "$HERE/target/mps2_an500.ld" -Wl,--gc-sections -Wl,-Map="$out/replay.map" \
            "${objs[@]}" "$out/vectors.o" -lm -o "$out/replay.elf" || exit 2
        "$SIZE" "$out/rfpt.o" > "$out/size-controller.txt"
        set +e
        line="$(timeout 120 "$QEMU" -M mps2-an500 -nographic -monitor none -serial none \
            -semihosting-config enable=on,target=native -kernel "$out/replay.elf" 2>&1)"
        rc=$?
        set -e
        lines+=("$line")
        [ "$VERBOSE" = 1 ] && echo "$line"
        if [ $rc -ne 0 ] && [ $rc -ne 1 ]; then
            echo "run-qemu-tests.sh: QEMU failed on $name $precision (exit $rc): $line" >&2
            exit 2
        fi
        if [ "${joints:-1}" -gt 1 ]; then  # "NAME: E of N vectors bit-equal, ..." (last line)
            line="$(tail -n 1 <<<"$line")"
            summary="$(sed -n "s/^$name: [0-9]* of \([0-9]*\) vectors bit-equal.*/\1/p" \
                <<<"$line")"
        else
            summary="$(sed -n 's/.*: \([0-9]*\) vectors matched.*/\1/p' <<<"$line")"
        fi
        if [ $rc -ne 0 ] || [ -z "$summary" ]; then
            failed=1
            [ "$VERBOSE" = 1 ] || echo "$line" >&2
            continue
        fi
        n="$summary"
        e="$(sed -n 's/.*max relative error \([^,]*\),.*/\1/p' <<<"$line")"
        total=$((total + n))
        if [ "$precision" = double ]; then
            worst_double="$(awk -v a="$worst_double" -v b="$e" 'BEGIN{print (b+0>a+0)?b:a}')"
        else
            worst_float="$(awk -v a="$worst_float" -v b="$e" 'BEGIN{print (b+0>a+0)?b:a}')"
        fi
    done
done
if [ $failed -ne 0 ]; then
    echo "MISMATCH: $total vectors matched before the failing runs (see above)"
    exit 1
fi
worst="$(awk -v a="$worst_double" -v b="$worst_float" 'BEGIN{print (b+0>a+0)?b:a}')"
echo "$total vectors matched, max relative error $worst (double $worst_double," \
     "float $worst_float; ${#dirs[@]} scenarios x 2 precisions on qemu mps2-an500 Cortex-M7)"
