#!/usr/bin/env bash
# The exported policy on a Cortex-M4 class microcontroller (BENCHMARKS.md, "The policy on the
# robot"): flash and RAM with arm-none-eabi-size, instructions per frame under qemu's
# mps2-an386 with -icount. Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and
# qemu-system-arm; not run by the tests.
#
#   tools/policy-arm/run.sh C_DIR FRAMES.txt
#
# C_DIR: `engram export --c` output; FRAMES.txt: frames in the replay harness's format
# (`cargo run --release -p engram-export --example equivalence -- B N SEED OUT` writes one).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
c_dir="$1"
frames="$2"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cpu=(-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16)

# The policy alone: what it adds to a firmware's flash (text + data) and RAM (data + bss).
arm-none-eabi-gcc -std=c99 -Os "${cpu[@]}" -Wall -Wextra -Werror -fstack-usage \
  -ffunction-sections -fdata-sections -c "$c_dir/engram_policy.c" -o "$work/engram_policy.o"
echo "== the policy object (-Os), bytes =="
arm-none-eabi-size "$work/engram_policy.o"
echo "== deepest stack frames (-fstack-usage) =="
sort -t$'\t' -k2 -n -r "$work/engram_policy.su" | head -5

# Linked with the libm it states, in an image with no harness: what it pulls in.
cat > "$work/only.c" <<'C'
#include "engram_policy.h"
static float s[ENGRAM_N_SENSORS];
int main(void) { engram_policy_motor m; engram_policy_reset(); engram_policy_pose(0, 0, 0);
  engram_policy_step(s, &m); return (int)m.behavior; }
C
arm-none-eabi-gcc -std=c99 -Os "${cpu[@]}" -I "$c_dir" -ffunction-sections -fdata-sections \
  -Wl,--gc-sections --specs=nosys.specs "$work/only.c" "$c_dir/engram_policy.c" -lm \
  -o "$work/only.elf"
echo "== linked with libm and a stub main (--gc-sections, nosys), bytes =="
arm-none-eabi-size "$work/only.elf"

# Instructions per frame.
arm-none-eabi-gcc -std=c99 -Os "${cpu[@]}" -I "$c_dir" -T "$here/mps2.ld" \
  --specs=rdimon.specs "$here/startup.c" "$here/bench.c" "$c_dir/engram_policy.c" -lm \
  -o "$work/bench.elf"
shift_=0
out="$(timeout 600 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -serial none -semihosting-config enable=on,target=native -icount shift=$shift_ \
  -kernel "$work/bench.elf" < "$frames")"
echo "$out"
# Instructions per SysTick tick from the calibration loop (2 x 100000 instructions).
echo "$out" | awk '/^calibration/ { k = $3 / $5 }
  /^frames/ { printf "instructions per tick %.2f; instructions per frame: mean %.0f, per event frame %.0f, max %.0f; at 100 MHz (1 instruction per cycle): %.1f us mean, %.1f us max\n",
    k, $6 * k / $2, ($4 > 0 ? $8 * k / $4 : 0), $10 * k, $6 * k / $2 / 100, $10 * k / 100 }'
