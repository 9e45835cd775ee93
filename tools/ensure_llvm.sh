#!/usr/bin/env bash
# drjit 1.5 aborts on libLLVM 14/15 ("Cannot select ... fminimum"); it needs libLLVM >= 16.
set -eu
for f in /usr/lib/*/libLLVM-1[6-9]*.so* /usr/lib/*/libLLVM-[2-9][0-9]*.so* /usr/lib/llvm-1[6-9]/lib/libLLVM*.so* /usr/lib/*/libLLVM.so.1[6-9]* /usr/lib/*/libLLVM.so.[2-9][0-9]*; do
  [ -e "$f" ] && exit 0
done
if [ "$(id -u)" = "0" ]; then
  echo "polarwater: installing libllvm19 (drjit needs libLLVM >= 16)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
else
  echo "polarwater: drjit needs libLLVM >= 16. Run: sudo apt-get install -y libllvm19" >&2
  exit 1
fi
