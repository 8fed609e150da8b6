#!/usr/bin/env python3
"""tests/fuzz/gen_seeds.py - write the committed seed corpora tests/fuzz/corpus/<name>/
(except the encoder-made MAVLink 2 frames: gen_mavlink_seeds.c). Standard library only.
Valid inputs come from the repository (tests/data, tests/unit fixtures, tools/); a few
invalid ones are added by hand. Run from the repository root:
    python3 tests/fuzz/gen_seeds.py
"""
import math
import os
import random
import struct
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CORPUS = os.path.join(ROOT, "tests", "fuzz", "corpus")


def put(name, fname, data):
    d = os.path.join(CORPUS, name)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, fname), "wb") as f:
        f.write(data)


def repo(path):
    with open(os.path.join(ROOT, path), "rb") as f:
        return f.read()


# ---- runconfig ---------------------------------------------------------------
put("runconfig", "sfm-rpi-example.yaml", repo("tools/sfm-rpi-example.yaml"))
put("runconfig", "minimal.yaml", "camera:\n  width: 640\n  height: 480\n")
put("runconfig", "all_sections.yaml",
    "camera: {device: /dev/video2, pixel_format: GREY, width: 752, height: 480, fps: 20,"
    " calibration: cam.yaml, skip_repeated: false}\n"
    "extrinsics: {R_bc: [1, 0, 0, 0, 1, 0, 0, 0, 1], p_bc: [0, 0, 0]}\n"
    "estimator: {meas_var: 1.0e-6, max_features: 32, max_subfilters: 16, joseph: 1, cpu: -1}\n"
    "frontend: {features: 48, redetect_below: 24, sigma_px: 0.7, klt_win: 15, klt_levels: 3,"
    " klt_max_iter: 30, klt_eps: 0.01, klt_max_residual: 40, klt_fb_threshold: 1.0,"
    " corner_quality: 0.01, corner_min_distance: 12, anchor_patches: true, fb_with_templates: false,"
    " patch_max_dissimilarity: 0.1, patch_max_iter: 10, patch_max_stretch: 1.5, patch_eps: 0.01,"
    " patch_win: 11, patch_deform_sigma: 0.1, patch_max_correction_px: 1.0}\n"
    "mavlink: {endpoint: 'udp:127.0.0.1:14550', sysid: 1, compid: 197, message: vision_position_estimate}\n"
    "gpio: {chip: gpiochip0, cycle_line: 17, led_line: -1, trigger_line: 22, optional: true}\n"
    "apriltag: {family: tag25h9, size: 0.1, id: 3, every: 2, cpu: 1}\n"
    "scale: {source: reference_depth, reference_depth: 2.5}\n")
# invalid ones (tests/unit/test_runconfig.c)
put("runconfig", "bad_unknown_key.yaml", "camera:\n  width: 640\n  hieght: 480\n")
put("runconfig", "bad_range.yaml", "camera:\n  width: 100000\n")
put("runconfig", "bad_vec.yaml", "extrinsics:\n  p_bc: [1, 2]\n")
put("runconfig", "bad_syntax.yaml", "camera:\n  width: [640\n")
put("runconfig", "bad_estimator.yaml", "estimator:\n  q_vee: 1\n")
put("runconfig", "empty.yaml", "")

# ---- camera_yaml -------------------------------------------------------------
put("camera_yaml", "replay_camera.yaml", repo("tests/data/replay/camera.yaml"))
put("camera_yaml", "ros_ok.yaml",
    "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    "  data: [458.5, 0, 320.25, 0, 457.75, 240.125, 0, 0, 1]\ndistortion_model: plumb_bob\n"
    "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.28, 0.07, 0.0002, -0.0001, 0.0015]\n"
    "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [458.5, 0, 320.25, 0, 0, 457.75, 240.125, 0, 0, 0, 1, 0]\n")
put("camera_yaml", "ros_4coef.yaml",
    "# calibration of the front camera\ncamera_matrix:\n  data:\n    - 500\n    - 0\n    - 319.5\n    - 0\n"
    "    - 501\n    - 239.5\n    - 0\n    - 0\n    - 1\nimage_height: 480  # pixels\nimage_width: 640\n"
    "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 4, data: [-0.1, 0.01, 1e-3, -2E-4]}\n")
put("camera_yaml", "ros_none.yaml",
    "image_width: 320\nimage_height: 240\n"
    "camera_matrix: {rows: 3, cols: 3, data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}\n"
    "distortion_model: none\ndistortion_coefficients: {rows: 1, cols: 0, data: []}\n")
put("camera_yaml", "euroc_sensor.yaml",
    "# General sensor definitions.\nsensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\n\n"
    "T_BS:\n  cols: 4\n  rows: 4\n  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,\n"
    "         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,\n"
    "        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,\n"
    "         0.0, 0.0, 0.0, 1.0]\n\nrate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\n"
    "intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\n"
    "distortion_model: radial-tangential\n"
    "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n")
put("camera_yaml", "bad_skew.yaml",
    "image_width: 320\nimage_height: 240\ncamera_matrix: {data: [250, 1, 160, 0, 250, 120, 0, 0, 1]}\n")
put("camera_yaml", "bad_mixed.yaml", "image_width: 320\nresolution: [320, 240]\n")
put("camera_yaml", "bad_two_docs.yaml",
    "image_width: 320\nimage_height: 240\ncamera_matrix: {data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}\n---\na: 1\n")

# ---- tracks_csv --------------------------------------------------------------
tracks = repo("tests/data/replay/tracks.csv").split(b"\n")
put("tracks_csv", "replay_head.csv", b"\n".join(tracks[:120]) + b"\n")
put("tracks_csv", "small.csv", "frame,t,id,u,v\n0,0.0,1,10.5,20.25\n0,0.0,2,30,40\n2,0.066,1,11,21\n")
put("tracks_csv", "crlf_bom.csv", b"\xef\xbb\xbfframe,t,id,u,v\r\n5,1.5,4294967295,-1e3,2E-2\r\n6,1.6,0,0,0")
put("tracks_csv", "bad_time.csv", "frame,t,id,u,v\n0,1.0,1,1,1\n1,1.0,1,1,1\n")
put("tracks_csv", "bad_dup.csv", "frame,t,id,u,v\n0,0,1,1,1\n0,0,1,2,2\n")
put("tracks_csv", "bad_header.csv", "frame,t,id,u\n")
put("tracks_csv", "bad_blank.csv", "frame,t,id,u,v\n0,0,1,1,1\n\n1,1,1,1,1\n")

# ---- sequence ----------------------------------------------------------------
SEP = b"\n--\n"


def png(w, h, color=0, depth=8, rows=None, interlace=0, plte=None, trns=None):
    """A PNG; rows are the raw scanlines without filter bytes (filter 0 added)."""
    ch = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[color]
    bpr = (w * ch * depth + 7) // 8
    if rows is None:
        rows = [bytes(((x * 37 + y * 11) & 0xFF) for x in range(bpr)) for y in range(h)]
    if interlace:
        raw = b""  # Adam7: the passes' reduced images (only 8-bit samples here)
        px = ch * depth // 8
        for r0, c0, dr, dc in ((0, 0, 8, 8), (0, 4, 8, 8), (4, 0, 8, 4), (0, 2, 4, 4), (2, 0, 4, 2), (0, 1, 2, 2),
                               (1, 0, 2, 1)):
            cols = list(range(c0, w, dc))
            if not cols:
                continue
            for y in range(r0, h, dr):
                raw += b"\x00" + b"".join(rows[y][x * px:(x + 1) * px] for x in cols)
    else:
        raw = b"".join(b"\x00" + r for r in rows)

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, interlace))
    if plte:
        out += chunk(b"PLTE", plte)
    if trns:
        out += chunk(b"tRNS", trns)
    return out + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def pgm(w, h, maxval=255, ascii=False):
    if ascii:
        px = " ".join(str((x * 7 + y * 3) % (maxval + 1)) for y in range(h) for x in range(w))
        return ("P2\n# ascii\n%d %d # size\n%d\n%s\n" % (w, h, maxval, px)).encode()
    if maxval > 255:
        return b"P5\n%d %d\n%d\n" % (w, h, maxval) + b"".join(
            struct.pack(">H", (x * 257 + y) % (maxval + 1)) for y in range(h) for x in range(w))
    return b"P5\n# test\n%d %d\n%d\n" % (w, h, maxval) + bytes((x + y) % (maxval + 1) for y in range(h) for x in range(w))


CAM16 = (b"image_width: 32\nimage_height: 24\ncamera_matrix: {rows: 3, cols: 3, data: [30, 0, 15.5, 0, 30, 11.5, 0, 0, 1]}\n"
         b"distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.01, 0, 0, 0]}\n")
EUROC16 = (b"sensor_type: camera\nresolution: [32, 24]\nintrinsics: [30, 30, 15.5, 11.5]\n"
           b"distortion_model: radial-tangential\ndistortion_coefficients: [0, 0, 0, 0]\n")


def seq(layout, index=b"", gt=b"", cam=b"", *images):
    return bytes([layout]) + SEP.join([index, gt, cam] + list(images))


put("sequence", "plain_scaled_cam", seq(0, b"", b"", CAM16, pgm(64, 48)))
put("sequence", "plain_pgm_png", seq(0, b"", b"", CAM16, pgm(32, 24), png(32, 24)))
put("sequence", "plain_times_gt", seq(0, b"# seconds\r\n100.5\r\n1.00625e2\r\n  101  \r\n",
                                      b"100.5 0 0 0 0 0 0 1\n101 0.1 0 0 0 0 0 1\n", b"",
                                      pgm(32, 24, ascii=True), pgm(32, 24, maxval=1000), png(32, 24, color=2)))
put("sequence", "euroc", seq(1, b"#timestamp [ns],filename\n1403636579763555584,0.pgm\n1403636579813555456,1.png\n",
                             b"#timestamp,p_x,p_y,p_z,q_w,q_x,q_y,q_z\n1403636579758555392,4.688,-1.786,0.783,0.534,-0.153,-0.827,-0.082\n"
                             b"1403636579763555584,4.688,-1.786,0.787,0.534,-0.152,-0.827,-0.082\n",
                             EUROC16, pgm(32, 24, maxval=65535), png(32, 24, color=6)))
put("sequence", "euroc_mav0", seq(6, b"1,0.png\n2,0.png\n", b"", b"", png(32, 24, color=3, plte=bytes(range(48)) * 16,
                                                                        rows=[bytes(range(16)) * 2] * 24)))
put("sequence", "tum", seq(3, b"# color images\n1305031102.175304 0.png\n1305031102.211214 1.pgm\n",
                           b"1305031102.1 1.3 0.6 1.6 0.6 0.6 -0.3 -0.3\n1305031102.2 1.3 0.6 1.6 0.6 0.6 -0.3 -0.3\n",
                           CAM16, png(32, 24, color=4), pgm(32, 24)))
put("sequence", "tum_interlaced", seq(3, b"1 0.png\n", b"", b"", png(32, 24, interlace=1)))
put("sequence", "png_gray16", seq(0, b"", b"", b"", png(9, 7, depth=16)))
put("sequence", "png_gray2", seq(0, b"", b"", b"", png(9, 7, depth=2)))
put("sequence", "bad_size_differs", seq(0, b"", b"", b"", pgm(32, 24), pgm(8, 8)))
put("sequence", "bad_truncated_png", seq(0, b"", b"", b"", png(32, 24)[:60]))
put("sequence", "bad_time_order", seq(3, b"2 0.pgm\n1 1.pgm\n", b"", b"", pgm(4, 4), pgm(4, 4)))
put("sequence", "bad_pgm_header", seq(0, b"", b"", b"", b"P5\n16 x\n255\n"))

# ---- tagcheck ----------------------------------------------------------------
def i16(v):
    return struct.pack("<h", max(-32768, min(32767, int(round(v)))))


def tag_input(consistent, size_cm, n, rays=True, seed=1, noise=1.0):
    rnd = random.Random(seed)
    out = bytes([1 if consistent else 0, size_cm])
    if consistent:
        out += struct.pack("<H", 1990)  # s = 2.0
        out += i16(1000) + i16(-2000) + i16(500) + i16(300) + i16(-200) + i16(1500)
    for k in range(n):
        out += bytes([1 if rays else 0])
        if consistent:
            # the camera circles the tag's neighbourhood looking roughly at it
            ang = 0.3 * math.sin(k * 0.7)
            vals = [0, ang * 1e4, 0, 400 * math.cos(k), 300 * math.sin(k), -1500 + 50 * k]
            vals += [rnd.gauss(0, 50 * noise) for _ in range(6)] + [rnd.gauss(0, 100 * noise) for _ in range(8)]
        else:
            vals = [rnd.uniform(-3000, 3000) for _ in range(3)] + [rnd.uniform(-3000, 3000) for _ in range(3)]
            vals += [rnd.uniform(-3000, 3000) for _ in range(3)] + [rnd.uniform(-3000, 3000) for _ in range(3)]
            vals += [rnd.uniform(-2000, 2000) for _ in range(8)]
        out += b"".join(i16(v) for v in vals)
    return out


put("tagcheck", "consistent_12_rays", tag_input(True, 16, 12))
put("tagcheck", "consistent_30_norays", tag_input(True, 16, 30, rays=False, seed=2))
put("tagcheck", "consistent_8_nosize", tag_input(True, 0, 8, seed=3))
put("tagcheck", "raw_10", tag_input(False, 16, 10, seed=4))
put("tagcheck", "raw_2", tag_input(False, 5, 2, seed=5))
put("tagcheck", "one_sighting", tag_input(True, 16, 1))

# ---- mavlink_rx: MAVLink 1 frames (the MAVLink 2 ones: gen_mavlink_seeds.c) ---
def x25(data, crc=0xFFFF):
    for b in data:
        t = (b ^ (crc & 0xFF)) & 0xFF
        t = (t ^ (t << 4)) & 0xFF
        crc = ((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)) & 0xFFFF
    return crc


def v1(msgid, payload, crc_extra, seq=0, sysid=1, compid=1):
    hdr = bytes([len(payload), seq, sysid, compid, msgid])
    crc = x25(bytes([crc_extra]), x25(hdr + payload))
    return b"\xfe" + hdr + payload + struct.pack("<H", crc)


# HEARTBEAT: custom_mode u32, type, autopilot (12 PX4), base_mode, system_status, mavlink_version
hb = struct.pack("<IBBBBB", 0, 2, 12, 81, 4, 3)
put("mavlink_rx", "v1_heartbeat_px4", v1(0, hb, 50))
put("mavlink_rx", "v1_two_heartbeats", v1(0, hb, 50, seq=1) + v1(0, hb, 50, seq=2, compid=190))
print("seeds written to", CORPUS)
