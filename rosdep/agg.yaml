# rosdep source for the pip keys of rosdep/python.yaml that ros/rosdistro does not have.
# Add it once on a rig (README, "On a rig with ROS 2 from apt"):
#   echo "yaml file://$PWD/rosdep/agg.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-agg.list && rosdep update
# Generated from rosdep/python.yaml; tests/test_dependencies.py checks the two agree.
python3-fpsample-pip:
  debian:
    pip:
      packages:
      - fpsample
  fedora:
    pip:
      packages:
      - fpsample
  rhel:
    pip:
      packages:
      - fpsample
  ubuntu:
    pip:
      packages:
      - fpsample
python3-laspy-pip:
  debian:
    pip:
      packages:
      - laspy
  fedora:
    pip:
      packages:
      - laspy
  rhel:
    pip:
      packages:
      - laspy
  ubuntu:
    pip:
      packages:
      - laspy
python3-lazrs-pip:
  debian:
    pip:
      packages:
      - lazrs
  fedora:
    pip:
      packages:
      - lazrs
  rhel:
    pip:
      packages:
      - lazrs
  ubuntu:
    pip:
      packages:
      - lazrs
python3-mcap-pip:
  debian:
    pip:
      packages:
      - mcap
  fedora:
    pip:
      packages:
      - mcap
  rhel:
    pip:
      packages:
      - mcap
  ubuntu:
    pip:
      packages:
      - mcap
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages:
      - mcap-ros2-support
  fedora:
    pip:
      packages:
      - mcap-ros2-support
  rhel:
    pip:
      packages:
      - mcap-ros2-support
  ubuntu:
    pip:
      packages:
      - mcap-ros2-support
python3-onnx-pip:
  debian:
    pip:
      packages:
      - onnx
  fedora:
    pip:
      packages:
      - onnx
  rhel:
    pip:
      packages:
      - onnx
  ubuntu:
    pip:
      packages:
      - onnx
python3-onnxruntime-pip:
  debian:
    pip:
      packages:
      - onnxruntime
  fedora:
    pip:
      packages:
      - onnxruntime
  rhel:
    pip:
      packages:
      - onnxruntime
  ubuntu:
    pip:
      packages:
      - onnxruntime
python3-pycocotools-pip:
  debian:
    pip:
      packages:
      - pycocotools
  fedora:
    pip:
      packages:
      - pycocotools
  rhel:
    pip:
      packages:
      - pycocotools
  ubuntu:
    pip:
      packages:
      - pycocotools
python3-pycolmap-pip:
  debian:
    pip:
      packages:
      - pycolmap
  fedora:
    pip:
      packages:
      - pycolmap
  rhel:
    pip:
      packages:
      - pycolmap
  ubuntu:
    pip:
      packages:
      - pycolmap
python3-pye57-pip:
  debian:
    pip:
      packages:
      - pye57
  fedora:
    pip:
      packages:
      - pye57
  rhel:
    pip:
      packages:
      - pye57
  ubuntu:
    pip:
      packages:
      - pye57
python3-rosbags-pip:
  debian:
    pip:
      packages:
      - rosbags
  fedora:
    pip:
      packages:
      - rosbags
  rhel:
    pip:
      packages:
      - rosbags
  ubuntu:
    pip:
      packages:
      - rosbags
python3-ruptures-pip:
  debian:
    pip:
      packages:
      - ruptures
  fedora:
    pip:
      packages:
      - ruptures
  rhel:
    pip:
      packages:
      - ruptures
  ubuntu:
    pip:
      packages:
      - ruptures
python3-torch-pip:
  debian:
    pip:
      packages:
      - torch
  fedora:
    pip:
      packages:
      - torch
  rhel:
    pip:
      packages:
      - torch
  ubuntu:
    pip:
      packages:
      - torch
python3-torchvision-pip:
  debian:
    pip:
      packages:
      - torchvision
  fedora:
    pip:
      packages:
      - torchvision
  rhel:
    pip:
      packages:
      - torchvision
  ubuntu:
    pip:
      packages:
      - torchvision
python3-zstandard-pip:
  debian:
    pip:
      packages:
      - zstandard
  fedora:
    pip:
      packages:
      - zstandard
  rhel:
    pip:
      packages:
      - zstandard
  ubuntu:
    pip:
      packages:
      - zstandard
