#!/usr/bin/env bash
# One idempotent set-up for a fresh Debian 12 machine, used by every Makefile target:
#   1. the Debian packages of deps/debian.txt (apt-get, only the missing ones),
#   2. the virtualenv .venv from /usr/bin/python3 --system-site-packages with the pinned
#      requirements.txt (reinstalled only when requirements.txt changed),
#   3. catkin_make of src/ (incremental), whose devel/setup.bash then puts .venv first on PATH.
# Each step says what it does; a run with everything in place only checks and rebuilds.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
say() { printf '[setup] %s\n' "$*"; }

# 1. Debian packages
mapfile -t wanted < <(grep -vE '^[[:space:]]*(#|$)' deps/debian.txt | awk '{print $1}' | sort -u)
have=$(dpkg-query -W -f='${db:Status-Abbrev} ${Package}\n' "${wanted[@]}" 2>/dev/null | awk '$1=="ii" {print $2}' | sort -u || true)
missing=$(comm -23 <(printf '%s\n' "${wanted[@]}") <(printf '%s\n' "$have"))
if [ -n "$missing" ]; then
  say "installing Debian packages: $(echo $missing)"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends $missing
else
  say "Debian packages: all ${#wanted[@]} of deps/debian.txt installed"
fi

# 2. virtualenv with the pinned PyPI packages
if [ ! -x .venv/bin/python ]; then
  say "creating .venv from /usr/bin/python3 --system-site-packages"
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
if [ ! -f .venv/.requirements.stamp ] || [ requirements.txt -nt .venv/.requirements.stamp ]; then
  say "installing requirements.txt into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt
  cp requirements.txt .venv/.requirements.stamp
else
  say "virtualenv: .venv up to date with requirements.txt"
fi

# 3. catkin build of the workspace
say "catkin_make (incremental) of src/"
mkdir -p build devel
touch build/CATKIN_IGNORE
log=build/catkin_make.log
if ! catkin_make --source . -DPYTHON_EXECUTABLE="$root/.venv/bin/python3" -DCATKIN_ENABLE_TESTING=OFF >"$log" 2>&1; then
  tail -n 40 "$log"
  say "catkin_make failed; full log in $log"
  exit 1
fi
say "ready: source devel/setup.bash"
