# DMControl settings of the paper's table (tab:hydmc) and the authors' code.
render_size: 100          # "Image size before augmentation"
frame_stack: 3
action_repeat:            # per task; "4 otherwise"
  default: 4
  cartpole-swingup: 8
  finger-spin: 2
  walker-walk: 2
  reacher-hard: 2
  hopper-hop: 2
camera_id:                # quadruped looks through camera 2 (DrQ-v2); every other task camera 0
  default: 0
  quadruped-walk: 2
  quadruped-run: 2
# Fast CPU render settings (model.vis.quality fields): a small shadow map, no MSAA and coarser tessellation of
# curved geoms. Measured at 100x100 on 2 CPU cores: 2.7-3.8x faster renders than the suite's defaults on
# cheetah, walker, cartpole and finger, with 0.58-0.78 / 255 mean pixel change.
fast_render:
  shadowsize: 512
  offsamples: 0
  numslices: 12
  numstacks: 12
