# conda env create -f environment.yml && conda activate nmr_lite
# Same packages as requirements.txt, plus meshplot (conda-forge only).
name: nmr_lite
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pytorch=2.13.0=cpu*
  - numpy
  - scipy
  - trimesh
  - igl
  - meshplot
  - matplotlib
  - tqdm
  - psutil
  - jupyterlab
  - nbval
  - nbformat
  - nbclient
  - ipykernel
  - ipywidgets
  - pythreejs
  - pytest
  - hypothesis
  - pip
  - pip:
      - pymeshlab
      - manifold3d
      - -e .
