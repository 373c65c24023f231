# Sourced by run.sh and test.sh: makes sure a Vulkan driver is present, installing Mesa's software
# driver (lavapipe) only when none is, and gives wgpu a private runtime dir (silences a warning).
#
# A driver is an ICD manifest (*.json) where the Vulkan loader looks for one: the files named by
# VK_DRIVER_FILES / VK_ICD_FILENAMES, else the icd.d folders under XDG_CONFIG_DIRS, /etc,
# XDG_DATA_DIRS, /usr/local/share and /usr/share. HITEX_ICD_DIRS (colon-separated) replaces the
# folder list; tests use it.
have_vulkan_driver() {
  local list f d
  list="${VK_DRIVER_FILES:-${VK_ICD_FILENAMES:-}}"
  if [ -n "$list" ]; then
    local IFS=:
    for f in $list; do
      [ -f "$f" ] && return 0
      for d in "$f"/*.json; do [ -f "$d" ] && return 0; done
    done
    return 1
  fi
  local dirs="${HITEX_ICD_DIRS:-}"
  if [ -z "$dirs" ]; then
    local cfg="${XDG_CONFIG_DIRS:-/etc/xdg}" data="${XDG_DATA_DIRS:-/usr/local/share:/usr/share}"
    dirs="$(printf '%s/vulkan/icd.d:' ${cfg//:/ })/etc/vulkan/icd.d:$(printf '%s/vulkan/icd.d:' ${data//:/ })/usr/local/share/vulkan/icd.d:/usr/share/vulkan/icd.d"
  fi
  local IFS=:
  for d in $dirs; do
    for f in "$d"/*.json; do [ -f "$f" ] && return 0; done
  done
  return 1
}
if ! have_vulkan_driver; then
  echo "no Vulkan driver found: installing mesa-vulkan-drivers (lavapipe)" >&2
  if [ "$(id -u)" -eq 0 ]; then
    SUDO=""
  elif command -v sudo >/dev/null 2>&1; then
    SUDO="sudo"
  else
    echo "error: no Vulkan driver, and installing one needs root or sudo: install mesa-vulkan-drivers (or a GPU driver)" >&2
    exit 2
  fi
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y mesa-vulkan-drivers
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d /tmp/hitex-xdg.XXXXXX)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
