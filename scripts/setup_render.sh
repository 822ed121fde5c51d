#!/usr/bin/env bash
# Install the system libraries MuJoCo's headless renderer (MUJOCO_GL=egl) loads, on Debian/Ubuntu:
#   libEGL.so.1 (libegl1) and libOpenGL.so.0 (libopengl0): the GLVND loaders PyOpenGL opens;
#   an EGL vendor (libegl-mesa0, or NVIDIA's driver) and Mesa's software/DRI drivers (libgl1-mesa-dri).
# Installs only what is missing, only as root with apt-get; otherwise prints a note. Always exits 0,
# so that `make venv` never fails because of it.
set -u

note() { echo "setup_render: $*" >&2; }

ldconfig_bin=$(command -v ldconfig || echo /sbin/ldconfig)
if ! libs=$("$ldconfig_bin" -p 2>/dev/null); then
  note "cannot list shared libraries (no ldconfig); skipping the EGL check"
  exit 0
fi
has_lib() { grep -q "[[:space:]]$1 " <<<"$libs"; }

missing=()
has_lib libEGL.so.1 || missing+=(libegl1)
has_lib libOpenGL.so.0 || missing+=(libopengl0)
if ! has_lib libEGL_nvidia.so.0; then
  has_lib libEGL_mesa.so.0 || missing+=(libegl-mesa0)
  compgen -G "/usr/lib/*/dri/swrast_dri.so" >/dev/null || missing+=(libgl1-mesa-dri)
fi
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  note "MuJoCo EGL rendering needs: ${missing[*]} (install them as root, e.g. apt-get install -y ${missing[*]})"
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt_install() { apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null 2>&1; }
if apt_install || { apt-get update -q >/dev/null 2>&1 && apt_install; }; then
  note "installed ${missing[*]}"
else
  note "could not install ${missing[*]} with apt-get; rendering (MUJOCO_GL=egl) may not work"
fi
exit 0
