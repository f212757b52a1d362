# Conda environment for `snakemake --sdm conda` (generated from envs/requirements.lock;
# tests/test_environment.py keeps the pins in agreement with the lock).
name: lightning-pipe
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy==2.4.6
      - numba==0.68.1
      - llvmlite==0.50.0
      - scipy==1.17.1
      - pandas==3.1.2
      - pyarrow==26.0.1
      - pyyaml==6.0.4
      - jsonschema==4.26.0
      - mcap==1.6.0
      - mcap-ros2-support==0.6.0
      - rawpy==0.28.0
      - tifffile==2026.3.3
      - openexr==3.5.3
      - opencv-python-headless==5.1.0.95
      - scikit-image==0.26.0
      - torch==2.13.0
      - optuna==5.1.0
      - evo==1.38.1
      - pyorbslam3==0.1.1
      - onnx==1.23.2
      - onnxruntime==1.32.0
      - matplotlib==3.11.2
      - tqdm==4.70.1
      - snakemake==9.27.1
      - -e ..
