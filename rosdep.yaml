# rosdep keys that shimmy_ros needs and rosdistro does not define (yet). Use with:
#   echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-shimmy-ros.list
#   rosdep update && rosdep install --from-paths . -y
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-dask-distributed-pip:
  debian:
    pip:
      packages: [dask, distributed, cryptography, dask-jobqueue]
  ubuntu:
    pip:
      packages: [dask, distributed, cryptography, dask-jobqueue]
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
python3-salib-pip:
  debian:
    pip:
      packages: [SALib]
  ubuntu:
    pip:
      packages: [SALib]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-websockets-pip:
  debian:
    pip:
      packages: [websockets]
  ubuntu:
    pip:
      packages: [websockets]
python3-yourdfpy-pip:
  debian:
    pip:
      packages: [yourdfpy]
  ubuntu:
    pip:
      packages: [yourdfpy]
