# Source this file (bash) to get a shell with ephem ready:
#
#     source scripts/env.sh
#
# It bootstraps the workspace if needed (scripts/bootstrap: .venv and the
# colcon build; silent when up to date), then activates .venv, puts the
# ROS 2 Jazzy wheels (or a sourced /opt/ros/jazzy) and install/ on the paths,
# and puts every package's entry points (install/<pkg>/lib/<pkg>) on PATH,
# so `python -m ephem_bringup.sweep ...`, `pytest`, `exchange_demo --help` work.
# Discovery is kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
# unless you set it yourself.

if [ -z "${BASH_VERSION:-}" ]; then
  echo "ephem: scripts/env.sh needs bash (colcon's setup scripts are bash here)" >&2
  return 1 2>/dev/null || exit 1
fi

_ephem_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

if ! bash "$_ephem_root/scripts/bootstrap"; then
  unset _ephem_root
  return 1 2>/dev/null || exit 1
fi

_ephem_prepend() {  # _ephem_prepend VAR DIR: put DIR first in VAR, once
  local var="$1" dir="$2" current
  current=":${!var:-}:"
  current="${current//:$dir:/:}"
  current="${current#:}"
  current="${current%:}"
  export "$var=$dir${current:+:$current}"
}

_ephem_venv="$_ephem_root/.venv"
VIRTUAL_ENV_DISABLE_PROMPT="${VIRTUAL_ENV_DISABLE_PROMPT:-1}"
# shellcheck disable=SC1091
source "$_ephem_venv/bin/activate"

# The workspace overlay: ephem_interfaces' libraries and Python modules, the
# ament_python packages (symlinked to src/), chained after the underlay (the
# wheels in .venv, whose .venv/local_setup.bash the bootstrap wrote, or the
# sourced /opt/ros/jazzy).
_ephem_nounset=0
case "$-" in *u*) _ephem_nounset=1; set +u ;; esac
# shellcheck disable=SC1091
source "$_ephem_root/install/setup.bash"
[ "$_ephem_nounset" = 1 ] && set -u

for _ephem_dir in "$_ephem_root"/install/*/lib/ephem_*; do
  [ -d "$_ephem_dir" ] && _ephem_prepend PATH "$_ephem_dir"
done

export EPHEM_ROOT="$_ephem_root"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

unset _ephem_root _ephem_venv _ephem_dir _ephem_nounset
unset -f _ephem_prepend
