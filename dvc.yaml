# The ISE pipeline (SPEC §1). Each stage is a thin script in stages/ named after it; paths come in
# through `cmd`, and `deps` list the script and every ise/ module it imports (tests/test_dvc.py checks).
stages:
  calibrate:
    cmd: python stages/calibrate.py --params params.yaml --out reports/calibration
    deps:
      - stages/calibrate.py
      - ise/envs
      - ise/params.py
      - ise/plots.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - calibrate
    metrics:
      - reports/calibration/summary.json:
          cache: false
    outs:
      - reports/calibration/brick_grid.json:
          cache: false
    plots:
      - reports/calibration/push_bar.png:
          cache: false
      - reports/calibration/pick_bar.png:
          cache: false
      - reports/calibration/slide_brick.png:
          cache: false
      - reports/calibration/open_box.png:
          cache: false
      - reports/calibration/turn_faucet.png:
          cache: false
      - reports/calibration/slide_brick_grid.png:
          cache: false
