# sfm-ekf run configuration: a Raspberry Pi 4 with a USB camera looking
# forward, talking MAVLink to a flight controller on the UART.
# Every key is optional; unknown keys are errors (typos do not pass).

camera:
  device: /dev/video0          # V4L2 capture node
  pixel_format: YUYV           # GREY, YUYV, UYVY, YU12 (I420), NV12, NV21 (the luma is used) or MJPG (decoded to grey)
  width: 640
  height: 480
  fps: 30                      # the estimator loop runs at this rate
  calibration: /etc/sfm/camera.yaml   # ROS camera_info, Kalibr camchain, OpenCV or EuRoC sensor.yaml

extrinsics:
  # camera to body (FRD: x forward, y right, z down): X_body = R_bc X_cam + p_bc
  # a forward-looking camera: camera z -> body x, camera x -> body y, camera y -> body z
  R_bc: [0, 0, 1,
         1, 0, 0,
         0, 1, 0]
  p_bc: [0.10, 0.0, 0.02]      # metres, camera position in the body frame

estimator:
  # any filter parameter by name (include/sfm_ekf.h); these are the defaults
  cpu: 2                       # pin the estimator thread to CPU 2 (-1: not pinned)
  q_V: 1.0e-7                  # sigma_v of the paper (3.4), per frame
  q_omega: 1.0e-7
  transient_frames: 30         # paper 3.3: one second without new features
  noise_adapt: 1               # learn each track's noise and its time correlation from the residuals
                               # (README "Time-correlated tracking noise"); 0: the paper's white noise
  reanchor_carry: 2            # a re-anchoring's new world is the camera itself, its error moved into
                               # the points but along the depth reference's ray (README "Re-anchoring");
                               # 1: all of it (the unit steps); 0: the estimate's fixed transform
  anchor_every_frame: 1        # re-anchor on every frame: the camera's T is one frame's motion, so (11)'s
                               # depth column is linearized at a T one frame's error off, not the drift's

frontend:
  features: 64                 # tracks kept (main filter plus subfilters)
  sigma_px: 0.5                # pixel noise of the tracker
  klt_win: 21
  klt_levels: 4

mavlink:
  endpoint: serial:/dev/ttyAMA0:921600   # or udp:192.0.2.1:14550, udpin:14550
  sysid: 1
  compid: 197                  # MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
  message: odometry            # or vision_position_estimate for older autopilots

gpio:
  chip: gpiochip0
  cycle_line: 17               # a pulse at the start of every estimator cycle
  led_line: 27                 # steady: tracking, blinking: initializing, off: lost
  trigger_line: -1             # camera trigger output at the frame rate (-1: unused)
  optional: true               # a missing chip or busy line is a warning, not an error

# The ground-truth check: an AprilTag of known size in view gives the metric scale and the
# estimator's error (summary JSON, NAMED_VALUE_FLOAT tag_err/tag_scale on MAVLink). Detection
# runs in its own thread and never holds the 33 ms loop.
apriltag:
  family: tag36h11
  size: 0.16                   # metres, black square edge; 0 turns the check off
  id: -1                       # -1: the first id seen defines the frame
  every: 3                     # detect on every 3rd frame (10 Hz at 30 fps)
  cpu: 3                       # the detector thread on its own CPU, away from the estimator

scale:
  source: none                 # none (filter units) | reference_depth | apriltag (metres in the
                               # tag frame once converged; quality 0 until then)
  reference_depth: 1.0         # metres, with source reference_depth
