#!/usr/bin/env bash
# Installs exactly the Debian bookworm packages tcmpc-ibvs uses, then configures and builds
# (Release) into build/. Idempotent: when everything is installed it only rebuilds.
#   --tests  also what only the tests use: node and npm (Debian's nodejs and npm, only when
#            `node` or `npm` is missing) and the npm packages of the test peers, installed
#            from their lock file (tests/peers/node-mavlink: the independent MAVLink decoder;
#            tests/peers/ros2-bag-writer: the independent ROS 2 bag writer)
set -euo pipefail
cd "$(dirname "$0")/.."

TESTS=0
for arg in "$@"; do
  case $arg in
    --tests) TESTS=1 ;;
    *)
      echo "usage: scripts/setup.sh [--tests]" >&2
      exit 2
      ;;
  esac
done

PACKAGES=(
  cmake g++ make pkg-config
  libeigen3-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libbenchmark-dev
  # ViSP components only (libvisp-dev would pull in all of them): core (moments,
  # vpQuadProg, camera XML), visual-features (moment features), vs (vpServo, tests) and
  # robot (a dependency of vs)
  libvisp-core-dev libvisp-visual-features-dev libvisp-vs-dev libvisp-robot-dev
  # ViSP's AprilTag detector (vpDetectorAprilTag, with its own AprilTag copy); libapriltag
  # for the tag families' bit patterns that the synthetic camera draws
  libvisp-detection-dev libapriltag-dev
  # ROS 2 bags for replay: MCAP chunks (zstd, lz4) and rosbag2 sqlite3 storage
  libzstd-dev liblz4-dev libsqlite3-dev
  # MRPT: opengl (the synthetic camera's scene and its offscreen EGL renderer) and obs
  # (rawlog observations; pulls in img, poses, serialization)
  libmrpt-opengl-dev libmrpt-obs-dev
  # headless OpenGL through EGL on Mesa's software rasteriser (llvmpipe): no X server
  libegl1 libegl-mesa0 libgl1-mesa-dri
  # test data: ViSP's dataset, for its real photograph of 12 AprilTags (replay tests)
  visp-images-data
  # ROS 1 bags for replay, without roscore or catkin: rosbag_storage (Bag, View; not
  # librosbag-dev, which adds roscpp and topic_tools), roscpp_serialization and ros::Time
  # (libroscpp-core-dev), the sensor_msgs headers (Image, CompressedImage, CameraInfo)
  librosbag-storage-dev libroscpp-core-dev libsensor-msgs-dev
  # tests only: the bag test writes its bags with Debian's python3-rosbag (an independent
  # writer) and its PNGs with ViSP's vpImageIo (io; already pulled in by robot)
  python3-rosbag python3-sensor-msgs libvisp-io-dev
  # compare's plots: scripts/plot.py draws its PNGs with matplotlib (Agg; tests: plot_script)
  python3-matplotlib
)

if ((TESTS)); then
  # An existing node (say from another source) is kept: Debian's npm would not install beside it
  command -v node >/dev/null 2>&1 || PACKAGES+=(nodejs)
  command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The test peers' npm packages, exactly as locked (no dev or peer dependencies: the peer
# runs plain JavaScript); skipped while node_modules was installed from this same lock file.
if ((TESTS)); then
  for peer in tests/peers/node-mavlink tests/peers/ros2-bag-writer; do
    want=$(sha256sum "$peer/package-lock.json" | cut -d' ' -f1)
    if [[ $(cat "$peer/node_modules/.setup-stamp" 2>/dev/null) != "$want" ]]; then
      echo "setup: npm ci in $peer"
      log=$(mktemp)
      if ! npm ci --prefix "$peer" --no-audit --no-fund --omit=dev --omit=peer >"$log" 2>&1; then
        cat "$log" >&2
        echo "setup: npm ci failed in $peer" >&2
        exit 1
      fi
      rm -f "$log"
      echo "$want" >"$peer/node_modules/.setup-stamp"
    fi
  done
fi

JOBS=${JOBS:-$(nproc)}
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
echo "setup: building (log: build/build.log)"
if ! cmake --build build -j"$JOBS" >build/build.log 2>&1; then
  grep -E "error|Error" build/build.log | head -40 >&2
  echo "setup: build failed; see build/build.log" >&2
  exit 1
fi
echo "setup: built build/bin/tcmpc-ibvs"
