format: sslrl-camera-calibration
version: 1
camera: top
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
  - [-0.006899184691488925, -784.9393567479185, -319.55270619249836, 255568.32724061294]
  - [-784.6335447429469, -0.03362602093865129, -239.62820003667792, 372049.65371448325]
  - [0.00045130937947335053, -0.00010240923848531697, -0.9999998929160903, 799.7803585382416]
  lens: null
quality:
  points_collected: 96
  points_used: 72
  outliers_rejected: 0
  heldout_points: 24
  heldout_rejected: 0
  reprojection_px: {count: 72, rms: 0.06692157321038496, mean: 0.047854772378907354,
    median: 0.030705451024572825, max: 0.20522708583971205}
  heldout_px: {count: 24, rms: 0.08453145031924315, mean: 0.06652506054276194, median: 0.043146598734642494,
    max: 0.19435683232493406}
  heldout_mm: {count: 24, rms: 0.06850464995488449, mean: 0.05364678572066337, median: 0.03420815711044568,
    max: 0.14968707983565085}
