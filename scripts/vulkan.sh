# Sourced by run.sh and test.sh: makes sure a Vulkan driver is present, installing Mesa's software
# driver (lavapipe) when none is, and gives wgpu a private runtime dir (silences a warning).
have_vulkan_driver() {
  ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1
}
if ! have_vulkan_driver; then
  echo "no Vulkan driver found: installing mesa-vulkan-drivers (lavapipe)" >&2
  if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y mesa-vulkan-drivers
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d /tmp/hitex-xdg.XXXXXX)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
