# Every third-party Python module the packages import, with the rosdep key their package.xml
# declares and the pip distribution their setup.py requires (and requirements.txt pins).
# tests/test_dependencies.py checks the imports, package.xml and setup.py against this list,
# and resolves every key marked `ours` with rosdep itself from rosdep/agg.yaml.
#   module: {key: rosdep key, pip: distribution, source: rosdistro | ours}
# rosdistro: a key of ros/rosdistro's rosdep database (apt on Ubuntu/Debian, or its own
# -pip key). ours: a pip key rosdistro does not have; rosdep/agg.yaml defines it (README:
# "On a rig with ROS 2 from apt" adds that file as a rosdep source).
numpy: {key: python3-numpy, pip: numpy, source: rosdistro}
scipy: {key: python3-scipy, pip: scipy, source: rosdistro}
cv2: {key: python3-opencv, pip: opencv-python-headless, source: rosdistro}
skimage: {key: python3-skimage, pip: scikit-image, source: rosdistro}
matplotlib: {key: python3-matplotlib, pip: matplotlib, source: rosdistro}
yaml: {key: python3-yaml, pip: PyYAML, source: rosdistro}
tqdm: {key: python3-tqdm, pip: tqdm, source: rosdistro}
open3d: {key: python3-open3d-pip, pip: open3d, source: rosdistro}
mujoco: {key: python3-mujoco-pip, pip: mujoco, source: rosdistro}
torch: {key: python3-torch-pip, pip: torch, source: ours}
torchvision: {key: python3-torchvision-pip, pip: torchvision, source: ours}
onnxruntime: {key: python3-onnxruntime-pip, pip: onnxruntime, source: ours}
pycolmap: {key: python3-pycolmap-pip, pip: pycolmap, source: ours}
pycocotools: {key: python3-pycocotools-pip, pip: pycocotools, source: ours}
fpsample: {key: python3-fpsample-pip, pip: fpsample, source: ours}
ruptures: {key: python3-ruptures-pip, pip: ruptures, source: ours}
rosbags: {key: python3-rosbags-pip, pip: rosbags, source: ours}
mcap: {key: python3-mcap-pip, pip: mcap, source: ours}
mcap_ros2: {key: python3-mcap-ros2-support-pip, pip: mcap-ros2-support, source: ours}
zstandard: {key: python3-zstandard-pip, pip: zstandard, source: ours}
PIL: {key: python3-pil, pip: pillow, source: rosdistro}
laspy: {key: python3-laspy-pip, pip: laspy, source: ours}
pye57: {key: python3-pye57-pip, pip: pye57, source: ours}
# LAZ decompression behind laspy (agg_core.cloudio reads LAZ through it)
lazrs: {key: python3-lazrs-pip, pip: lazrs, source: ours, also_for: [agg_core]}
# imported through another library (torch.onnx.export needs it; agg_segment2d runs without it, slower)
onnx: {key: python3-onnx-pip, pip: onnx, source: ours, also_for: [agg_segment2d]}
