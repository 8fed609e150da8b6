camera: {device: /dev/video2, pixel_format: GREY, width: 752, height: 480, fps: 20, calibration: cam.yaml, skip_repeated: false}
extrinsics: {R_bc: [1, 0, 0, 0, 1, 0, 0, 0, 1], p_bc: [0, 0, 0]}
estimator: {meas_var: 1.0e-6, max_features: 32, max_subfilters: 16, joseph: 1, cpu: -1}
frontend: {features: 48, redetect_below: 24, sigma_px: 0.7, klt_win: 15, klt_levels: 3, klt_max_iter: 30, klt_eps: 0.01, klt_max_residual: 40, klt_fb_threshold: 1.0, corner_quality: 0.01, corner_min_distance: 12, anchor_patches: true, fb_with_templates: false, patch_max_dissimilarity: 0.1, patch_max_iter: 10, patch_max_stretch: 1.5, patch_eps: 0.01, patch_win: 11, patch_deform_sigma: 0.1, patch_max_correction_px: 1.0}
mavlink: {endpoint: 'udp:127.0.0.1:14550', sysid: 1, compid: 197, message: vision_position_estimate}
gpio: {chip: gpiochip0, cycle_line: 17, led_line: -1, trigger_line: 22, optional: true}
apriltag: {family: tag25h9, size: 0.1, id: 3, every: 2, cpu: 1}
scale: {source: reference_depth, reference_depth: 2.5}
