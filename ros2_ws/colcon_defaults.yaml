# colcon defaults for the neck workspace (used through COLCON_DEFAULTS_FILE by bootstrap.sh).
build:
  build-base: build
  install-base: install
  cmake-args:
    - -DBUILD_TESTING=OFF
test:
  build-base: build
  install-base: install
