format: sslrl-camera-calibration
version: 1
camera: front
image_size: {width: 640, height: 480}
created_utc: '2026-12-13T19:29:05+00:00'
source: twin seed=0 grid=5x5 z=[30.0, 70.0, 110.0, 150.0]
tag:
  id: 0
  offset_mm: [0.0, 0.0, 90.0]
model:
  type: projective_3x4
  units: robot frame mm -> raw image pixels (OpenCV convention, pixel centres at integers)
  projection:
  - [88.30869629911224, 681.5875686393266, -147.44566347012184, 164840.42085603904]
  - [67.28103679481357, -41.47633942031442, -664.8903509771009, 145544.07073137432]
  - [-0.7531034810911927, 0.46831943977269574, -0.4620736403424414, 742.4087734628819]
  lens: null
quality:
  points_collected: 40
  points_used: 30
  outliers_rejected: 0
  heldout_points: 10
  heldout_rejected: 0
  reprojection_px: {count: 30, rms: 0.11281885378880922, mean: 0.09200622071121352,
    median: 0.08617482067007749, max: 0.2663548919441003}
  heldout_px: {count: 10, rms: 0.27046694480831096, mean: 0.20517263938128566, median: 0.14438919037438575,
    max: 0.6127412938815782}
  heldout_mm: {count: 10, rms: 0.22265437077941466, mean: 0.18636391044600736, median: 0.14554853317427985,
    max: 0.49805399686166546}
